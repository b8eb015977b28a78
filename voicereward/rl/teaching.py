"""A person teaches the robot: the loop of acting, watching, speaking late, and learning.

This is the paper's interaction with time put back in. The robot acts once every
``step_seconds``; a (simulated) person watches each step end and, unless silent or still
speaking, says what they think of it after a reaction delay (:mod:`voicereward.rl.human`).
The feedback is stamped at the *start of speech*, but the learner only gets it once the
utterance is over and recognised (``speech_seconds + recognition_seconds`` later), and by
then the robot has moved on: the credit window (:mod:`voicereward.rl.credit`) shares the
feedback among the steps that were happening a moment before the person began to speak.

One step of the loop:

1. feedback whose transcript has arrived is credited and given to the learner;
2. the robot picks its action from the learner's scores (epsilon-greedy, see
   :class:`TeachConfig`), and the environment moves (its reward is 0 in ``reward="none"``);
3. a reward learner (:class:`~voicereward.rl.q_learner.QLearner`) trains on the transition
   where the task has a reward; for the paper's reward shaping (learner ``"dqn"``) the
   transition waits until no more feedback can be credited to it, then trains on ``r + f``;
4. the person watches the step end and may start to speak.

Learners (:data:`LEARNERS`): ``"tamer"`` (:mod:`~voicereward.rl.tamer`, TAMER+RL where there
is a reward), ``"shaping"`` (:mod:`~voicereward.rl.policy_shaping`), and ``"dqn"``: Algorithm 1,
the paper's ``r_t <- r_t + f_t`` (with the feedback credited in time instead of arriving at
once).

**Advice** (issue 30): a person who says what the robot should have done (a correction,
"hold it": :mod:`voicereward.rl.advice`) is credited by the same window; each credited step
reads the advice relative to its own action (:func:`~voicereward.rl.advice.advised_actions`)
and the feedback learner gets the sets with the feedback. The paper's ``r + f`` takes it as a
shaping term on the taken action only: ``f = +|value|`` where the action is in the advised
set, ``-|value|`` where it is not (a correction of the action taken is a criticism of it,
and ``r + f`` has no other action to tell about).

Grading is the paper's (:mod:`voicereward.rl.evaluation`) on the policy the learner would
follow greedily, every ``eval_every_feedbacks`` spoken feedbacks and every
``eval_every_episodes`` episodes: the first evaluation with every state at 95% gives the
feedbacks and environment steps to convergence.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import torch

from voicereward.errors import UserError
from voicereward.rl.advice import advised_sets
from voicereward.rl.credit import DEFAULT_SPEECH_WINDOW, CreditWindow
from voicereward.rl.dqn import NetworkConfig, QNetwork
from voicereward.rl.env import ImageConfig, TableBalancingEnv, TableTaskConfig, load_images
from voicereward.rl.evaluation import is_converged, state_accuracy
from voicereward.rl.human import SimulatedHuman
from voicereward.rl.images import STATES, TableImages
from voicereward.rl.policy_shaping import PolicyShapingLearner, ShapingConfig
from voicereward.rl.q_learner import QLearner
from voicereward.rl.tamer import TamerConfig, TamerLearner

LEARNERS = ("tamer", "shaping", "dqn")

TRAINER_ONLY_EPSILON = {"tamer": 0.5, "shaping": 0.0}
"""Exploration where the person is the only teacher. TAMER acting greedily on ``H`` never
tries an action that criticism in other states made look bad where it is right: on clean
images (development seeds 1000-1005, 100 oracle feedbacks) greedy TAMER converged in 1 of 6
runs, with epsilon 0.5 in 6 of 6. Policy shaping draws its actions from its policy, which
explores by itself (6 of 6 with no epsilon)."""

LEARNER_MIN_CONFIDENCE = 0.8
"""The calibrated gate's threshold for a feedback learner (policy shaping, TAMER) taught by
voice: below it the pipeline gives no feedback. Lower than the library's own (chosen for
<= 3% wrong signs on natural speech, issue 28), because a learner that weighs feedback by the
person's consistency loses more by a dropped feedback than by a wrong sign: on development
seeds 1000-1011, clean voice, policy shaping learned every state within 150 feedbacks in
12/12 runs at 0.8 against 10/12 at the library's 0.94, with 79% of the clips answered
against 44% (``eval/results/teach-gate/``)."""

TEACH_IMAGES = ImageConfig(nuisance=0.2)
"""The images of the teaching study: the paper-matched grid's condition (nuisance 0.2)."""


@dataclass(frozen=True)
class TeachConfig:
    """One teaching run.

    :param learner: one of :data:`LEARNERS`
    :param feedback_budget: feedbacks the person speaks in the whole run, then falls silent
    :param max_episodes: the run ends after this many episodes at the latest (Table 3's
        20,000 where the task has a reward)
    :param step_seconds: how long one robot action takes (a knee move while carrying a table)
    :param recognition_seconds: from the end of speech to the transcript (the pipeline's time)
    :param credit: the credit window (default: for speech stamped at its start)
    :param epsilon: exploration probability; None: :data:`TRAINER_ONLY_EPSILON` where the
        person is the only teacher, Table 3's 0.2 where the task has a reward (and for the
        paper's ``dqn``)
    :param eval_every_feedbacks: grade the policy every this many spoken feedbacks
    :param eval_every_episodes: ... and every this many episodes (0: never)
    :param stop_at_convergence: end the run at the first converged evaluation
    :param convergence_threshold: per-state share of optimal greedy actions (the paper's 95%)
    :param eval_split: images graded: ``"test"`` (held out) or ``"train"``
    :param optimizer: the reward learner's optimizer
    :param learning_rate: its step size
    :param gamma: its discount factor
    :param target_sync_steps: its target network's sync period
    :param seed: seeds the networks, environment, exploration and replays
    :param torch_threads: torch's threads during the run
    :param task: the task (its ``reward_mode`` says whether a reward exists)
    :param network: the CNN shape of every network
    :param tamer: TAMER's settings
    :param shaping: policy shaping's settings
    """

    learner: str = "tamer"
    feedback_budget: int = 150
    max_episodes: int = 20_000
    step_seconds: float = 1.0
    recognition_seconds: float = 0.3
    credit: CreditWindow = DEFAULT_SPEECH_WINDOW
    epsilon: float | None = None
    eval_every_feedbacks: int = 5
    eval_every_episodes: int = 25
    stop_at_convergence: bool = False
    convergence_threshold: float = 0.95
    eval_split: str = "test"
    optimizer: str = "adam"
    learning_rate: float = 0.001
    gamma: float = 0.9
    target_sync_steps: int = 5
    seed: int = 0
    torch_threads: int = 1
    task: TableTaskConfig = field(
        default_factory=lambda: TableTaskConfig(images=TEACH_IMAGES, reward_mode="none")
    )
    network: NetworkConfig = field(default_factory=NetworkConfig)
    tamer: TamerConfig = field(default_factory=TamerConfig)
    shaping: ShapingConfig = field(default_factory=ShapingConfig)

    def __post_init__(self) -> None:
        if self.learner not in LEARNERS:
            raise UserError(f"unknown learner {self.learner!r}; use one of {', '.join(LEARNERS)}")
        if self.feedback_budget < 0 or self.max_episodes < 1:
            raise UserError("the feedback budget must be >= 0 and max_episodes >= 1")
        if self.step_seconds <= 0 or self.recognition_seconds < 0:
            raise UserError("step_seconds must be > 0 and recognition_seconds >= 0")
        if self.eval_every_feedbacks < 1 or self.eval_every_episodes < 0:
            raise UserError("eval_every_feedbacks must be >= 1, eval_every_episodes >= 0")
        if self.eval_split not in ("test", "train"):
            raise UserError(f"unknown eval split {self.eval_split!r}; use 'test' or 'train'")
        if self.epsilon is not None and not 0.0 <= self.epsilon <= 1.0:
            raise UserError(f"epsilon is a probability in [0, 1], got {self.epsilon}")

    @property
    def has_reward(self) -> bool:
        """Whether the task gives an environment reward (Table 1's or the sparse one)."""
        return self.task.reward_mode != "none"

    def exploration(self) -> float:
        """The epsilon actually used (see ``epsilon``)."""
        if self.epsilon is not None:
            return self.epsilon
        if self.has_reward or self.learner == "dqn":
            return 0.2
        return TRAINER_ONLY_EPSILON[self.learner]


@dataclass
class _Step:
    """One robot step as the loop remembers it, until no feedback can reach it any more."""

    start: float
    end: float
    obs: int
    action: int
    reward: float
    terminated: bool
    next_obs: int
    feedback: float = 0.0  # credited feedback, for the paper's r + f
    trained: bool = False
    optimal: int | None = None  # the right action (to count advice right and wrong)


@dataclass
class TeachResult:
    """What a teaching run produced.

    ``spoken`` counts the feedbacks the person began to say; ``given`` those that reached
    the learner with a value (the rest, ``not_understood``, the pipeline abstained on);
    ``evaluations`` holds each grading (``feedbacks`` spoken and ``steps`` taken by then).
    """

    config: TeachConfig
    trainer_label: str
    per_state_accuracy: dict[str, float]
    converged: bool
    spoken: int
    given: int
    not_understood: int
    steps: int
    episodes: int
    seconds: float
    evaluations: list[dict[str, Any]]
    consistency: float | None = None
    delays: list[float] = field(default_factory=list)
    advice_credit: dict[str, float] = field(
        default_factory=lambda: {"right": 0.0, "wrong": 0.0, "none": 0.0}
    )

    def first_convergence(self) -> dict[str, Any] | None:
        """The first evaluation that found the policy converged, if any."""
        return next((e for e in self.evaluations if e["converged"]), None)

    def summary(self) -> dict[str, Any]:
        """A JSON-ready summary (the configuration included)."""
        first = self.first_convergence()
        return {
            "learner": self.config.learner,
            "reward_mode": self.config.task.reward_mode,
            "trainer": self.trainer_label,
            "converged": self.converged,
            "per_state_accuracy": self.per_state_accuracy,
            "spoken": self.spoken,
            "given": self.given,
            "not_understood": self.not_understood,
            "steps": self.steps,
            "episodes": self.episodes,
            "seconds": round(self.seconds, 3),
            "first_converged_feedbacks": first["feedbacks"] if first else None,
            "first_converged_steps": first["steps"] if first else None,
            "first_converged_episode": first["episode"] if first else None,
            "consistency_estimate": self.consistency,
            "mean_delay": float(np.mean(self.delays)) if self.delays else None,
            "advice_credit": self.advice_credit,
            "evaluations": self.evaluations,
            "config": asdict(self.config),
        }


class _GreedyPolicy:
    """What grading asks of a learner: scores whose argmax is its greedy action."""

    def __init__(self, score: Callable[[torch.Tensor], torch.Tensor]) -> None:
        self.q_values = score


FEEDBACK_HALF_LIFE = 140
"""Episodes after the last feedback in which its weight against the reward learner halves
(0.995 per episode). Adam's baseline converged after 1,500-1,900 steps at nuisance 0.2 in a
first check (seeds 0-1): the feedback learner's guidance fades over a few hundred
episodes, early enough for the reward learner to correct a state the feedback got wrong."""


def feedback_weight(episodes_since_feedback: int) -> float:
    """How much the feedback learner counts against the reward learner, from 1 while the
    person speaks down to 0 (``0.5 ** (episodes / FEEDBACK_HALF_LIFE)``)."""
    return 0.5 ** (episodes_since_feedback / FEEDBACK_HALF_LIFE)


def _argmax(scores: torch.Tensor, rng: np.random.Generator) -> int:
    return int(scores.argmax())


def make_learner(
    config: TeachConfig, inputs: torch.Tensor
) -> TamerLearner | PolicyShapingLearner | None:
    """The feedback learner a configuration names (None for the paper's ``dqn``)."""
    if config.learner == "tamer":
        return TamerLearner(inputs, config.tamer, config.network, config.seed)
    if config.learner == "shaping":
        return PolicyShapingLearner(inputs, config.shaping, config.network, config.seed)
    return None


def teach(
    config: TeachConfig,
    human: SimulatedHuman,
    images: TableImages | None = None,
    on_feedback: Callable[[int], None] | None = None,
) -> TeachResult:
    """Run one teaching session of a simulated person and a learner, and grade it.

    :param config: the learner, task and timing
    :param human: who speaks (their consistency, silence, delay; their words through the
        pipeline when they speak with a voice trainer)
    :param images: train/test images; by default ``config.task.images``
    :param on_feedback: called with the number of spoken feedbacks after each one (progress)
    """
    images = images or load_images(config.task.images)
    env = TableBalancingEnv(config.task, split="train", images=images)
    torch.manual_seed(config.seed)
    explore_rng = np.random.default_rng([config.seed, 1])
    human.reseed(config.seed)
    preprocess = QNetwork(config.network).preprocess
    inputs = preprocess(torch.from_numpy(np.array(images.train.images)))
    graded = images.test if config.eval_split == "test" else images.train
    graded_inputs = preprocess(torch.from_numpy(np.array(graded.images)))

    learner = make_learner(config, inputs)
    q = None
    if config.has_reward or learner is None:
        q = QLearner(
            inputs,
            config.optimizer,
            config.learning_rate,
            config.gamma,
            config.target_sync_steps,
            config.network,
        )

    since_feedback = 0  # episodes since the last feedback was given: anneals its weight

    def scores(batch: torch.Tensor) -> torch.Tensor:
        q_values = q.q_values(batch) if q is not None else None
        if learner is None:
            return q_values
        return learner.scores(batch, q_values, feedback_weight(since_feedback))

    policy = _GreedyPolicy(scores)
    choose = getattr(learner, "choose", None) or _argmax
    epsilon = config.exploration()
    lag = human.model.speech_seconds + config.recognition_seconds
    # A step can be credited until the latest feedback about it arrives; the paper's r + f
    # trains a transition only then (its feedback is final).
    settle = config.credit.horizon + lag
    history: deque[_Step] = deque()
    pending: deque[tuple[float, float, Any]] = deque()  # (arrival, onset, utterance)
    evaluations: list[dict[str, Any]] = []
    delays: list[float] = []
    counts = {"spoken": 0, "processed": 0, "given": 0, "not_understood": 0}
    advice_credit = {"right": 0.0, "wrong": 0.0, "none": 0.0}
    steps = episode = 0
    converged_once = False

    def grade(now_episode: int) -> bool:
        accuracy = state_accuracy(
            policy, graded_inputs, graded.labels, config.task, preprocessed=True
        )
        converged = is_converged(accuracy, config.convergence_threshold)
        evaluations.append(
            {
                "feedbacks": counts["processed"],
                "given": counts["given"],
                "steps": steps,
                "episode": now_episode,
                "converged": converged,
                "per_state_accuracy": accuracy,
            }
        )
        return converged

    def train_settled(now: float) -> None:
        while history and (history[0].trained or now - history[0].end >= settle):
            old = history.popleft()
            if not old.trained and learner is None:
                old.trained = True
                q.update(
                    old.obs, old.action, old.reward + old.feedback, old.terminated, old.next_obs
                )

    def deliver(now: float, now_episode: int) -> bool:
        """Credit and learn from the feedback that has arrived; True once converged."""
        nonlocal converged_once, since_feedback
        while pending and pending[0][0] <= now:
            _, onset, utterance = pending.popleft()
            counts["processed"] += 1
            if utterance.value is None:
                counts["not_understood"] += 1
            else:
                counts["given"] += 1
                since_feedback = 0
                credited = list(history)
                # a step is judged by its outcome, shown when it ends (CreditWindow.event_weights)
                weights = config.credit.event_weights(np.array([s.end for s in credited]), onset)
                chosen = [(s, float(w)) for s, w in zip(credited, weights, strict=True) if w > 0]
                value = float(utterance.value)
                actions = [s.action for s, _ in chosen]
                advised = advised_sets(utterance.intent, utterance.advice, actions)
                if advised is not None:
                    count_advice(advice_credit, chosen, advised)
                if chosen and learner is not None:
                    learner.feedback(
                        [s.obs for s, _ in chosen],
                        actions,
                        value,
                        [w for _, w in chosen],
                        advised=advised,
                    )
                for k, (s, w) in enumerate(chosen):
                    s.feedback += w * shaping_value(value, s.action, advised, k)
            if counts["processed"] % config.eval_every_feedbacks == 0:
                converged_once |= grade(now_episode)
            if on_feedback is not None:
                on_feedback(counts["processed"])
        return converged_once

    previous_threads = torch.get_num_threads()
    torch.set_num_threads(config.torch_threads)
    start_time = time.perf_counter()
    try:
        for episode in range(config.max_episodes):
            _, info = env.reset(seed=config.seed if episode == 0 else None)
            obs = info["image_index"]
            while True:
                now = steps * config.step_seconds
                if deliver(now, episode) and config.stop_at_convergence:
                    break
                train_settled(now)
                # 2. act
                if explore_rng.random() < epsilon:
                    action = int(explore_rng.integers(len(STATES)))
                else:
                    action = choose(scores(inputs[obs : obs + 1])[0], explore_rng)
                _, reward, terminated, truncated, info = env.step(action)
                step = _Step(
                    now,
                    now + config.step_seconds,
                    obs,
                    action,
                    float(reward),
                    bool(terminated),
                    info["image_index"],
                    optimal=info["optimal_action"],
                )
                history.append(step)
                # 3. the reward learner (TAMER+RL, shaping with Q): at once; dqn: once settled
                if q is not None and learner is not None:
                    q.update(step.obs, action, step.reward, step.terminated, step.next_obs)
                    step.trained = True
                # 4. the person watches the step end
                if counts["spoken"] < config.feedback_budget:
                    utterance = human.watch(
                        steps, bool(info["target_reached"]), step.end, action, step.optimal
                    )
                    if utterance is not None:
                        counts["spoken"] += 1
                        delays.append(utterance.onset - step.end)
                        pending.append((utterance.onset + lag, utterance.onset, utterance))
                steps += 1
                if terminated or truncated:
                    break
                obs = step.next_obs
            if converged_once and config.stop_at_convergence:
                break
            since_feedback += 1
            every = config.eval_every_episodes
            if config.has_reward and every and (episode + 1) % every == 0:
                converged_once |= grade(episode + 1)
                if converged_once and config.stop_at_convergence:
                    break
            if not config.has_reward and counts["spoken"] >= config.feedback_budget and not pending:
                break  # the person has said all they will: nothing more can be learned
        if converged_once and config.stop_at_convergence:
            seconds = time.perf_counter() - start_time
            final = True  # the run ends at the evaluation that found it converged
        else:
            # feedback still on its way is delivered, as a person finishes a sentence
            deliver(float("inf"), episode + 1)
            train_settled(float("inf"))
            seconds = time.perf_counter() - start_time
            final = grade(episode + 1)
    finally:
        torch.set_num_threads(previous_threads)
    return TeachResult(
        config=config,
        trainer_label=human.label,
        per_state_accuracy=evaluations[-1]["per_state_accuracy"],
        converged=final,
        spoken=counts["spoken"],
        given=counts["given"],
        not_understood=counts["not_understood"],
        steps=steps,
        episodes=episode + 1,
        seconds=seconds,
        evaluations=evaluations,
        consistency=getattr(learner, "consistency", None),
        delays=delays,
        advice_credit=advice_credit,
    )


def count_advice(
    tally: dict[str, float],
    chosen: list[tuple[_Step, float]],
    advised: list[frozenset[int] | None],
) -> None:
    """Add the credit that advice gave to steps whose right action it named (``right``), to
    steps whose right action it excluded (``wrong``: harm, e.g. "more" credited to the step
    before the one meant), or to steps whose action it said nothing about (``none``)."""
    for (step, weight), chosen_set in zip(chosen, advised, strict=True):
        if chosen_set is None or step.optimal is None:
            tally["none"] += weight
        else:
            tally["right" if step.optimal in chosen_set else "wrong"] += weight


def shaping_value(
    value: float, action: int, advised: list[frozenset[int] | None] | None, k: int
) -> float:
    """The paper's ``f`` of a credited step: the feedback's value, or for advice about its
    action, ``+|value|`` where the action taken is advised and ``-|value|`` where not."""
    if advised is None or advised[k] is None:
        return value
    return abs(value) if action in advised[k] else -abs(value)
