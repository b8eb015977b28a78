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
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass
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
    :param episode: 0-based index of the episode (resets so far minus one)
    :param t: 0-based index of the step in its episode
    :param index: 0-based index of the step since the wrapper was made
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
    """Gives the feedback on one step (``reward=None`` in the record: none)."""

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


class VoiceFeedbackWrapper(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Adds a feedback source's value to the reward on the steps a schedule selects.

    :param env: any gymnasium environment
    :param source: gives a :class:`Feedback` for a :class:`Step`
    :param schedule: which episodes (or steps) get feedback; default Consec-VF, 100
        feedbacks in the first 100 episodes
    :param per: ``"episode"``: the schedule picks episodes and feedback comes at step
        ``at_step`` of each (the paper: after the first action); ``"step"``: it picks steps
        counted over the whole run
    :param at_step: with ``per="episode"``, the step of the episode that gets feedback

    ``feedback_requested``, ``feedback_given`` (feedback added to a reward),
    ``feedback_abstained`` (the source gave none) and ``feedback_sum`` count what happened.
    """

    def __init__(
        self,
        env: gym.Env,
        source: FeedbackSource,
        schedule: FeedbackSchedule | None = None,
        per: str = "episode",
        at_step: int = 0,
    ) -> None:
        # the recorded arguments let gymnasium rebuild the wrapper from env.spec; not copied:
        # a rebuilt wrapper asks the same source (models, a microphone cannot be copied)
        gym.utils.RecordConstructorArgs.__init__(
            self, source=source, schedule=schedule, per=per, at_step=at_step, _disable_deepcopy=True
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
        self._episode += 1
        self._t = 0
        self._observation = observation
        return observation, info

    def wants_feedback(self) -> bool:
        """Whether the next step gets feedback."""
        if self.per == "step":
            return self.schedule.selects(self._index)
        return self._t == self.at_step and self.schedule.selects(self._episode)

    def step(self, action: Any):
        if self._episode < 0:
            raise UserError("call reset() before step() on a VoiceFeedbackWrapper")
        asked = self.wants_feedback()
        observation, reward, terminated, truncated, info = self.env.step(action)
        if asked:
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
        return float(reward) + feedback.reward
