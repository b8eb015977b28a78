"""Voice feedback for any gymnasium environment: :class:`VoiceFeedbackWrapper`.

The wrapper is Algorithm 1's ``r_t <- r_t + f_t`` around someone else's environment and agent
(a Stable-Baselines3 model, a CleanRL script, a hand-written loop). On the steps a
:class:`voicereward.rl.feedback.FeedbackSchedule` selects it asks a *feedback source* for the
step's :class:`voicereward.reward.pipeline.Feedback`, adds its ``reward`` to the environment's
(``None``,
"not understood", adds nothing) and puts the record in ``info["voice_feedback"]``. The agent
never knows feedback was there; the wrapper counts what was given and what was abstained.

A feedback source is any callable ``source(step) -> Feedback`` of a :class:`Step`:

- :class:`TrainerFeedback`: a simulated human (the oracle, text or voice trainer of
  :mod:`voicereward.rl.feedback`) judging each step with a "was this step good?" function;
- :class:`AudioFeedback`: real speech, from a queue of clips or a callable returning audio (a
  microphone), heard by a :class:`voicereward.reward.pipeline.VoiceFeedback`.
- :class:`voicereward.live.feedback_source.LiveFeedback`: a person speaking through the page of
  ``voicereward live``, which shows each step the wrapper asks about.

By default the schedule picks episodes, as in the paper (feedback after an episode's first
action); ``per="step"`` makes it pick steps.

**Seeds.** ``reset(seed=s)`` starts the wrapper over from ``s``: the environment is reseeded,
the schedule starts again at its first episode (or step), and a source with a ``reseed(seed)``
method is reseeded (:class:`TrainerFeedback` reseeds its trainer: the phrases, voices and sign
flips it draws from then on are those of a trainer made with ``seed=s``, as in the paper's run of
seed ``s``). So the same seed and actions give the same rewards, and gymnasium's and
Stable-Baselines3's ``check_env`` pass with every trainer. ``reset()`` without a seed goes on:
the next episode, the same streams. Reseed once, at the start (as gymnasium advises): reseeding
every episode would ask the schedule's first episode every time, until the budget is spent.

**Budgets and vector environments.** A :class:`FeedbackBudget` caps the feedbacks a wrapper asks
for over its whole life (seeded resets do not refill it). By default each wrapper has its own, of
its schedule's ``total``, so a sub-environment behaves as it would alone (and one running in
another process needs nothing shared); one :class:`FeedbackBudget` passed to several wrappers is
shared: the sub-environments of a vector environment then get ``total`` feedbacks between them
(``across_processes=True`` for subprocess vector environments). Give each sub-environment its own
trainer, so that each follows its own seed: the factories of :mod:`voicereward.rl.feedback`
load one model per process, so in one process (``SyncVectorEnv``, ``DummyVecEnv``) the trainers
share it, while every subprocess worker loads its own (start them by forkserver or spawn: a
model loaded before a fork can hang the forked worker's first inference).
"""

from __future__ import annotations

import logging
import multiprocessing
import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from multiprocessing.reduction import ForkingPickler
from typing import Any, Protocol, SupportsFloat

import gymnasium as gym
import numpy as np

from voicereward.errors import UserError
from voicereward.reward.pipeline import Feedback
from voicereward.rl.feedback import FeedbackSchedule, RecordingTrainer, record_of

log = logging.getLogger(__name__)

INFO_KEY = "voice_feedback"
"""The ``info`` key that holds a step's :class:`Feedback` record (only on feedback steps)."""


@dataclass(frozen=True)
class Step:
    """One transition, as a feedback source sees it.

    :param observation: what the agent saw before acting
    :param action: what it did
    :param next_observation: what it saw after
    :param reward: the environment's reward (before any feedback)
    :param terminated, truncated: how the environment ended the episode, if it did
    :param info: the environment's ``info``
    :param episode: 0-based index of the episode (resets so far minus one, counted from the
        last seeded reset)
    :param t: 0-based index of the step in its episode
    :param index: 0-based index of the step since the wrapper was made, or last reset with a seed
    """

    observation: Any
    action: Any
    next_observation: Any
    reward: float
    terminated: bool
    truncated: bool
    info: dict[str, Any]
    episode: int
    t: int
    index: int


class FeedbackSource(Protocol):
    """Gives the feedback on one step (``reward=None`` in the record: none).

    A source may also have a ``reseed(seed)`` method, which the wrapper calls on
    ``reset(seed=...)`` (:class:`TrainerFeedback` has one)."""

    def __call__(self, step: Step) -> Feedback: ...


def target_reached(step: Step) -> bool:
    """The table task's "was this step good?": the table is balanced
    (``info["target_reached"]`` of :class:`voicereward.rl.env.TableBalancingEnv`)."""
    if "target_reached" not in step.info:
        raise UserError(
            "the default 'was this step good?' function reads info['target_reached'], which "
            "only the table-balancing environment gives; pass is_good=... for this environment"
        )
    return bool(step.info["target_reached"])


def no_feedback(reason: str) -> Feedback:
    """A record of no feedback, for a source that had nothing to hear."""
    return record_of(None, "", None, "none", "none", reason)


class TrainerFeedback:
    """A simulated trainer: judges the step good or bad, then says so.

    :param trainer: an :class:`~voicereward.rl.feedback.OracleTrainer`,
        :class:`~voicereward.rl.feedback.TextTrainer` or
        :class:`~voicereward.rl.feedback.VoiceTrainer`
        (e.g. :func:`voicereward.rl.feedback.make_trainer`)
    :param is_good: "was this step good?"; the default reads the table task's
        ``info["target_reached"]``
    """

    def __init__(
        self, trainer: RecordingTrainer, is_good: Callable[[Step], bool] = target_reached
    ) -> None:
        self.trainer = trainer
        self.is_good = is_good

    def __call__(self, step: Step) -> Feedback:
        return self.trainer.feedback(bool(self.is_good(step)))

    def reseed(self, seed: int) -> None:
        """Reseed the trainer's draws (a trainer without ``reseed`` is left as it is)."""
        reseed = getattr(self.trainer, "reseed", None)
        if reseed is not None:
            reseed(seed)


class AudioFeedback:
    """Feedback heard from real audio.

    :param audio: the clips to hear, one per feedback step, in order (paths, file bytes or
        arrays: anything :func:`voicereward.speech.audio.load_audio` reads); or a callable
        ``audio(step)`` returning the clip for a step (a microphone), or ``None`` when
        nobody spoke
    :param listener: ``(audio, sample_rate) -> Feedback``; default the process-wide
        :func:`voicereward.reward.pipeline.shared_feedback` (Whisper + MiniLM, loaded on first use)
    :param sample_rate: the rate of array clips (files carry their own)

    Running out of clips, or silence from the callable, is no feedback (with its reason); a
    clip that is not usable audio is no feedback too (the listener logs why).
    """

    def __init__(
        self,
        audio: Iterable[Any] | Callable[[Step], Any],
        listener: Callable[[Any, int | None], Feedback] | None = None,
        sample_rate: int | None = None,
    ) -> None:
        if isinstance(audio, str | bytes | os.PathLike | np.ndarray):
            raise UserError("AudioFeedback takes a list (or iterator) of clips, or a callable")
        self._next = audio if callable(audio) else _pop(iter(audio))
        self._listener = listener
        self.sample_rate = sample_rate

    @property
    def listener(self) -> Callable[[Any, int | None], Feedback]:
        if self._listener is None:
            from voicereward.reward.pipeline import shared_feedback

            self._listener = shared_feedback()
        return self._listener

    def __call__(self, step: Step) -> Feedback:
        clip = self._next(step)
        if clip is None:
            return no_feedback("no audio for this step")
        return self.listener(clip, self.sample_rate)


def _pop(clips: Any) -> Callable[[Step], Any]:
    return lambda step: next(clips, None)


class FeedbackBudget:
    """How many feedbacks the human gives in all, to one wrapper or to several that share it.

    A :class:`VoiceFeedbackWrapper` spends one on each step it asks about (understood or not:
    the human spoke); with none left it asks no more, whatever its schedule says. Reseeding a
    wrapper does not refill its budget.

    :param total: feedbacks in all
    :param across_processes: keep the count in shared memory, so that wrappers in other
        processes (the workers of gymnasium's ``AsyncVectorEnv`` or Stable-Baselines3's
        ``SubprocVecEnv``, started by fork, forkserver or spawn) spend this very budget. Without
        it the count lives in this process, and spending it in another (where a copy would
        quietly give every worker the whole budget) is an error.
    """

    def __init__(self, total: int, across_processes: bool = False) -> None:
        if total < 0:
            raise UserError(f"a feedback budget is >= 0 feedbacks, got {total}")
        self.total = int(total)
        self.across_processes = across_processes
        self._pid = os.getpid()
        self._used = 0
        # a spawn-context counter: inherited by fork, sent to forkserver and spawn workers
        self._shared = (
            multiprocessing.get_context("spawn").Value("q", 0) if across_processes else None
        )

    @property
    def used(self) -> int:
        """Feedbacks spent so far (by every wrapper sharing the budget)."""
        return self._used if self._shared is None else int(self._shared.value)

    @property
    def left(self) -> int:
        """Feedbacks still to give."""
        return self.total - self.used

    def take(self) -> bool:
        """Spend one feedback if one is left; whether one was."""
        if self._shared is not None:
            with self._shared.get_lock():
                if self._shared.value >= self.total:
                    return False
                self._shared.value += 1
                return True
        if os.getpid() != self._pid:
            raise UserError(
                "this FeedbackBudget was made in another process (a subprocess vector "
                "environment?): make it with across_processes=True to share it between "
                "processes, or give each environment its own (budget=None or a number)"
            )
        if self._used >= self.total:
            return False
        self._used += 1
        return True

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        if self._shared is not None:
            # through multiprocessing's own pickler, which knows how to send shared memory to a
            # worker being started (the vector environments send their env factories with
            # cloudpickle, which does not)
            state["_shared"] = ForkingPickler.dumps(self._shared)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        if isinstance(state["_shared"], bytes | bytearray | memoryview):
            state["_shared"] = ForkingPickler.loads(state["_shared"])
        self.__dict__.update(state)

    def __repr__(self) -> str:
        return f"FeedbackBudget(total={self.total}, used={self.used})"


class VoiceFeedbackWrapper(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Adds a feedback source's value to the reward on the steps a schedule selects.

    :param env: any gymnasium environment
    :param source: gives a :class:`Feedback` for a :class:`Step`
    :param schedule: which episodes (or steps) get feedback; default Consec-VF, 100
        feedbacks in the first 100 episodes
    :param per: ``"episode"``: the schedule picks episodes and feedback comes at step
        ``at_step`` of each (the paper: after the first action); ``"step"``: it picks steps
        counted over the whole run (from the last seeded reset)
    :param at_step: with ``per="episode"``, the step of the episode that gets feedback
    :param budget: the most feedbacks this wrapper asks for in its life: ``None`` (the default),
        its own budget of the schedule's ``total``; a number, its own budget of that many; a
        :class:`FeedbackBudget`, shared with every other wrapper given the same object

    ``feedback_requested``, ``feedback_given`` (feedback added to a reward),
    ``feedback_abstained`` (the source gave none) and ``feedback_sum`` count what happened
    over the wrapper's life (seeded resets do not clear them).
    """

    def __init__(
        self,
        env: gym.Env,
        source: FeedbackSource,
        schedule: FeedbackSchedule | None = None,
        per: str = "episode",
        at_step: int = 0,
        budget: FeedbackBudget | int | None = None,
    ) -> None:
        # the recorded arguments let gymnasium rebuild the wrapper from env.spec; not copied:
        # a rebuilt wrapper asks the same source (models, a microphone cannot be copied)
        gym.utils.RecordConstructorArgs.__init__(
            self,
            source=source,
            schedule=schedule,
            per=per,
            at_step=at_step,
            budget=budget,
            _disable_deepcopy=True,
        )
        super().__init__(env)
        if per not in ("episode", "step"):
            raise UserError(f"per must be 'episode' or 'step', got {per!r}")
        if at_step < 0:
            raise UserError(f"at_step must be >= 0, got {at_step}")
        self.source = source
        self.schedule = schedule or FeedbackSchedule("consec")
        self.per = per
        self.at_step = at_step
        if budget is None:
            budget = self.schedule.total
        self.budget = budget if isinstance(budget, FeedbackBudget) else FeedbackBudget(budget)
        self.feedback_requested = 0
        self.feedback_given = 0
        self.feedback_abstained = 0
        self.feedback_sum = 0.0
        self._episode = -1
        self._t = 0
        self._index = 0
        self._observation: Any = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        observation, info = self.env.reset(seed=seed, options=options)
        if seed is not None:  # start over from the seed: the schedule, the source's draws
            self._episode, self._index = -1, 0
            reseed = getattr(self.source, "reseed", None)
            if reseed is not None:
                reseed(seed)
        self._episode += 1
        self._t = 0
        self._observation = observation
        return observation, info

    def wants_feedback(self) -> bool:
        """Whether the next step gets feedback (the schedule picks it, the budget allows it)."""
        return self._scheduled() and self.budget.left > 0

    def _scheduled(self) -> bool:
        if self.per == "step":
            return self.schedule.selects(self._index)
        return self._t == self.at_step and self.schedule.selects(self._episode)

    def step(self, action: Any):
        if self._episode < 0:
            raise UserError("call reset() before step() on a VoiceFeedbackWrapper")
        scheduled = self._scheduled()
        observation, reward, terminated, truncated, info = self.env.step(action)
        if scheduled and self.budget.take():
            step = Step(
                self._observation,
                action,
                observation,
                float(reward),
                bool(terminated),
                bool(truncated),
                info,
                self._episode,
                self._t,
                self._index,
            )
            feedback = self.source(step)
            reward = self._apply(reward, feedback)
            info = {**info, INFO_KEY: feedback}
        self._observation = observation
        self._t += 1
        self._index += 1
        return observation, reward, terminated, truncated, info

    def _apply(self, reward: SupportsFloat, feedback: Feedback) -> SupportsFloat:
        self.feedback_requested += 1
        if feedback.reward is None:
            self.feedback_abstained += 1
            log.info("no feedback on this step: %s", feedback.reason)
            return reward
        self.feedback_given += 1
        self.feedback_sum += feedback.reward
        return float(reward) + float(feedback.reward)
