"""A feedback learner for your own loop: :class:`FeedbackAgent`.

:class:`~voicereward.rl.wrappers.VoiceFeedbackWrapper` adds a feedback to the environment's
reward, for an agent that learns from rewards. Where the person is the only teacher (the table
task's ``reward="none"``, a real robot) the feedback should be the learning signal itself: a
:class:`FeedbackAgent` holds one of the feedback learners of :mod:`voicereward.rl.teaching`
(policy shaping, :mod:`~voicereward.rl.policy_shaping`; TAMER, :mod:`~voicereward.rl.tamer`)
and credits each feedback in time, as a live session does (:mod:`voicereward.rl.credit`):

- :meth:`~FeedbackAgent.act` picks the action for an observation (an index into the image
  bank given, or an image);
- :meth:`~FeedbackAgent.observe` records a step taken (when its outcome was seen, what was
  seen, what was done);
- :meth:`~FeedbackAgent.give` hands it a feedback value stamped at the start of speech; the
  steps observed in the credit window before it share the feedback, and the learner learns.

Example: the table task without a reward, taught by an exact trainer on every step through the
wrapper (``info["voice_feedback"]``), the robot acting once a second and the trainer starting
to speak 0.6 s after each step ends::

    from voicereward.rl.agent import FeedbackAgent
    from voicereward.rl.env import ImageConfig, TableBalancingEnv, TableTaskConfig
    from voicereward.rl.feedback import FeedbackSchedule, OracleTrainer
    from voicereward.rl.wrappers import TrainerFeedback, VoiceFeedbackWrapper

    task = TableTaskConfig(images=ImageConfig(nuisance=0.0), reward_mode="none")
    env = VoiceFeedbackWrapper(
        TableBalancingEnv(task),
        TrainerFeedback(OracleTrainer()),
        FeedbackSchedule("consec", total=150),
        per="step",
    )
    agent = FeedbackAgent("shaping", images=env.unwrapped.bank)
    _, info = env.reset(seed=0)
    for t in range(150):
        seen = info["image_index"]
        action = agent.act(seen)
        _, _, terminated, truncated, info = env.step(action)
        agent.observe(step_end_time=t + 1.0, obs_index=seen, action=action)
        feedback = info.get("voice_feedback")
        if feedback is not None and feedback.reward is not None:
            agent.give(feedback.reward, speech_start_time=t + 1.6)
        if terminated or truncated:
            _, info = env.reset()

With real speech, stamp ``give`` with the time the person began to speak, and hear it
through the learners' gate, ``VoiceFeedback(min_confidence=LEARNER_MIN_CONFIDENCE)``
(:data:`voicereward.rl.teaching.LEARNER_MIN_CONFIDENCE`): a feedback learner loses more by a
dropped feedback than by a rare wrong sign. The live page's
:class:`~voicereward.live.feedback_source.LiveFeedback` says when it showed each step and when
the person began to speak about it (``time.monotonic()``)::

    source = LiveFeedback("my-session", wait_seconds=0)
    print("open", source.serve())
    env = VoiceFeedbackWrapper(TableBalancingEnv(task), source, FeedbackSchedule("consec", 150),
                               per="step")
    ...
        _, _, terminated, truncated, info = env.step(action)
        timing = source.last_timing  # this step's, once the wrapper asked about it
        agent.observe(timing["shown"], seen, action)
        feedback = info.get("voice_feedback")
        if feedback is not None and feedback.reward is not None:
            agent.give(feedback.reward, timing["speech_start"])

With a transcript's arrival only (:class:`~voicereward.rl.wrappers.AudioFeedback`), move it
back by :func:`voicereward.rl.credit.speech_start`. Grade the agent like a Q-network:
``state_accuracy(agent, agent.preprocess(images), labels, task, preprocessed=True)``
(:mod:`voicereward.rl.evaluation`). Its networks are tiny: one torch thread
(``torch.set_num_threads(1)``) trains them several times faster than many.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from voicereward.errors import UserError
from voicereward.rl.credit import DEFAULT_SPEECH_WINDOW, CreditWindow
from voicereward.rl.dqn import NetworkConfig, QNetwork
from voicereward.rl.images import ImageBank, TableImages
from voicereward.rl.teaching import TRAINER_ONLY_EPSILON, TeachConfig, make_learner

AGENT_LEARNERS = tuple(TRAINER_ONLY_EPSILON)
"""The learners a :class:`FeedbackAgent` can hold: ``"tamer"`` and ``"shaping"``."""


@dataclass
class _Seen:
    end: float
    index: int  # into the agent's bank
    action: int


class FeedbackAgent:
    """A feedback learner that acts, remembers its recent steps and learns from feedback.

    :param learner: ``"shaping"`` (policy shaping, the default) or ``"tamer"``
    :param images: the image bank observations index (an :class:`ImageBank`, the
        :class:`TableImages` whose training bank it is, or uint8 HWC images); None: pass the
        images themselves to :meth:`act` and :meth:`observe` (the agent keeps those that a
        feedback credits)
    :param network: the CNN's shape (the DQN's by default)
    :param seed: seeds the networks, the replay and the exploration
    :param credit: the credit window (default: for speech stamped at its start)
    :param epsilon: exploration probability; None:
        :data:`~voicereward.rl.teaching.TRAINER_ONLY_EPSILON` of the learner
    """

    def __init__(
        self,
        learner: str = "shaping",
        images: ImageBank | TableImages | np.ndarray | None = None,
        network: NetworkConfig | None = None,
        seed: int = 0,
        credit: CreditWindow = DEFAULT_SPEECH_WINDOW,
        epsilon: float | None = None,
    ) -> None:
        if learner not in AGENT_LEARNERS:
            raise UserError(f"unknown learner {learner!r}; use one of {', '.join(AGENT_LEARNERS)}")
        if epsilon is not None and not 0.0 <= epsilon <= 1.0:
            raise UserError(f"epsilon is a probability in [0, 1], got {epsilon}")
        self.network = QNetwork(network)  # preprocessing only: the learner has its own
        if isinstance(images, TableImages):
            images = images.train
        if isinstance(images, ImageBank):
            images = images.images
        self.indexed = images is not None
        if self.indexed:
            bank = self.preprocess(np.asarray(images))
        else:
            bank = torch.zeros((0, *self._input_shape()))
        torch.manual_seed(seed)
        self.learner = make_learner(
            TeachConfig(learner=learner, seed=seed, network=self.network.config), bank
        )
        self.credit = credit
        self.epsilon = TRAINER_ONLY_EPSILON[learner] if epsilon is None else epsilon
        self.rng = np.random.default_rng([seed, 1])
        self.history: deque[tuple[_Seen, torch.Tensor | None]] = deque()
        self.given = 0

    # -- images ----------------------------------------------------------------------------

    def preprocess(self, images: np.ndarray | torch.Tensor) -> torch.Tensor:
        """uint8 HWC images (N, H, W, 3) as the network's inputs."""
        batch = images if isinstance(images, torch.Tensor) else torch.from_numpy(np.array(images))
        return self.network.preprocess(batch)

    def _input_shape(self) -> tuple[int, ...]:
        from voicereward.rl.images import IMAGE_SHAPE

        return tuple(self.preprocess(np.zeros((1, *IMAGE_SHAPE), np.uint8)).shape[1:])

    def _input(self, observation: Any) -> tuple[int, torch.Tensor | None]:
        """(bank index, None) for an index; (-1, input) for an image."""
        if self.indexed:
            if isinstance(observation, np.ndarray) and observation.ndim == 3:
                raise UserError("this agent was given an image bank: pass the image's index")
            index = int(observation)
            if not 0 <= index < len(self.learner.inputs):
                raise UserError(f"image index {index} is outside the bank")
            return index, None
        array = np.asarray(observation)
        if array.ndim != 3:
            raise UserError("this agent has no image bank: pass the observation image (H, W, 3)")
        return -1, self.preprocess(array[None])

    # -- the loop --------------------------------------------------------------------------

    def q_values(self, inputs: torch.Tensor) -> torch.Tensor:
        """Action scores of preprocessed inputs; their argmax is the greedy policy (so
        :func:`voicereward.rl.evaluation.state_accuracy` grades the agent)."""
        return self.learner.scores(inputs)

    def act(self, observation: Any) -> int:
        """The action for an observation: an index into the bank, or an image (no bank)."""
        index, image = self._input(observation)
        inputs = self.learner.inputs[index : index + 1] if image is None else image
        if self.rng.random() < self.epsilon:
            return int(self.rng.integers(self.learner.model.head[-1].out_features))
        return self.learner.choose(self.q_values(inputs)[0], self.rng)

    def observe(self, step_end_time: float, obs_index: Any, action: int) -> None:
        """Remember a step: when its outcome was seen (seconds, the clock of :meth:`give`),
        the observation the action was taken on (index, or image without a bank), the action."""
        index, image = self._input(obs_index)
        self.history.append((_Seen(float(step_end_time), index, int(action)), image))
        while self.history and step_end_time - self.history[0][0].end > 2 * self.credit.horizon:
            self.history.popleft()

    def give(self, value: float, speech_start_time: float) -> list[tuple[int, int, float]]:
        """Learn from a feedback (value in [-1, 1]) whose speech began at
        ``speech_start_time``; returns the credited steps (bank index, action, weight),
        none when no step observed lies in the credit window."""
        if not self.history:
            return []
        seen = list(self.history)
        weights = self.credit.event_weights(np.array([s.end for s, _ in seen]), speech_start_time)
        pairs = zip(seen, weights, strict=True)
        chosen = [(s, image, float(w)) for (s, image), w in pairs if w > 0]
        if not chosen:
            return []
        indices = [self._keep(s, image) for s, image, _ in chosen]
        actions = [s.action for s, _, _ in chosen]
        self.learner.feedback(indices, actions, float(value), [w for _, _, w in chosen])
        self.given += 1
        return list(zip(indices, actions, [w for _, _, w in chosen], strict=True))

    def _keep(self, seen: _Seen, image: torch.Tensor | None) -> int:
        """The bank index of a credited step, adding its image to the bank (no bank given)."""
        if image is not None and seen.index < 0:
            self.learner.inputs = torch.cat([self.learner.inputs, image])
            seen.index = len(self.learner.inputs) - 1
        return seen.index

    @property
    def consistency(self) -> float | None:
        """Policy shaping's estimate of the trainer's consistency (None for TAMER)."""
        return getattr(self.learner, "consistency", None)

    def greedy(self, observations: Sequence[Any]) -> list[int]:
        """The greedy action for each observation (indices, or images without a bank)."""
        rows = [self._input(o) for o in observations]
        inputs = torch.cat([self.learner.inputs[i : i + 1] if x is None else x for i, x in rows])
        return self.q_values(inputs).argmax(dim=1).tolist()
