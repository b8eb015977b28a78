"""Training the live robot by voice alone: a feedback learner, and speech credited by its start.

``voicereward live --learner tamer|shaping`` makes the person the robot's teacher
(:mod:`voicereward.rl.tamer`, :mod:`voicereward.rl.policy_shaping`): the robot acts from the
learner's scores (``learner.choose``, with the exploration of
:data:`voicereward.rl.teaching.TRAINER_ONLY_EPSILON` where the task has no reward, Table 3's
epsilon where it has one), every step waits for feedback while the budget lasts, and each
understood feedback trains the learner. Where the task has a reward (``--reward table1`` or
``sparse``) the session's Q-network learns from it too, and the robot acts on both (TAMER+RL,
Advise's product), as in :mod:`voicereward.rl.teaching`.

**Credit by the start of speech** (:class:`SpeechClock`). A feedback is about what the robot
did a moment before the person *began* to speak, not before the transcript arrived:

1. the step's end is when the page showed its outcome: the page sends how long before the
   upload it showed the waiting step (``shown_ms_ago``); without it, when the step began to
   wait (the page shows it within one poll);
2. the start of speech is when the recording began (the page sends how long before the
   upload its first sample was captured, ``recorded_ms_ago``; both ages are measured by the
   page's own clock, so the browser's and the server's clocks need not agree) plus the onset
   of speech inside the clip (Silero VAD, :func:`speech_onset`). A clip without that stamp (a
   file sent with the page's file button, or an API client) is stamped by its arrival:
   :func:`voicereward.rl.credit.speech_start` of the transcript's arrival, the clip's length
   and the recognition time, plus the onset;
3. the steps shown are credited by :data:`~voicereward.rl.credit.DEFAULT_SPEECH_WINDOW`'s
   :meth:`~voicereward.rl.credit.CreditWindow.event_weights` at the start of speech. Since the
   session waits on each step, the credit mostly falls on the step shown, and some on the one
   before when the person spoke quickly after it. When no step lies inside the window (the
   person took longer than 2.5 s to start, or started before they could have reacted), the
   whole credit goes to the waiting step: the robot has been still since it was shown, so
   there is nothing else the remark can be about.

**Advice** (issue 30): a feedback whose transcript was understood as a correction ("lower
it", "the other way") or a ``hold`` ("keep still") and that passed the gate reaches the
learner as advice: per credited step, the actions it names relative to that step's action
(:func:`advised_sets`), as the teaching loop gives them; an evaluation reaches it as its value,
as before. The paper's ``dqn`` takes every feedback's value only, as it always did.

The delay (start of speech minus the waiting step's end) is measured for every feedback, in
every session (the paper's ``dqn`` too), logged with it and shown on the page. The credit is
logged with an applied feedback (each credited step's image index, action and weight), so a
resumed session replays it exactly.
"""

from __future__ import annotations

import json
import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from voicereward.errors import UserError
from voicereward.files import write_atomic
from voicereward.rl.advice import advised_sets
from voicereward.rl.credit import DEFAULT_SPEECH_WINDOW, CreditWindow, speech_start
from voicereward.rl.dqn import DQNConfig, QNetwork
from voicereward.rl.env import TableTaskConfig
from voicereward.rl.evaluation import state_accuracy
from voicereward.rl.images import STATES, ImageBank
from voicereward.rl.teaching import (
    LEARNER_MIN_CONFIDENCE,
    TRAINER_ONLY_EPSILON,
    TeachConfig,
    make_learner,
)
from voicereward.speech.audio import SAMPLE_RATE

LIVE_LEARNERS = ("dqn", "tamer", "shaping")
"""What a live session can train: ``dqn`` (the paper's Algorithm 1, feedback added to the
reward, the default) or a feedback learner of :mod:`voicereward.rl.teaching`."""

MAX_AGE_SECONDS = 3600.0
"""An upload's ``recorded_ms_ago`` and ``shown_ms_ago`` are at most this long (an hour)."""

KEPT_DELAYS = 50
"""Measured delays the page can show (the most recent)."""


def resolve_learner(stored: dict[str, Any] | None, learner: str | None) -> str:
    """The learner to run: a stored session's (``dqn`` for a folder from before learners), or
    ``learner`` (default ``dqn``) for a new one.

    :raises UserError: for an unknown learner, or one other than the stored session's
    """
    if learner is not None and learner not in LIVE_LEARNERS:
        raise UserError(f"unknown learner {learner!r}; use one of {', '.join(LIVE_LEARNERS)}")
    if stored is None:
        return learner or "dqn"
    trained = stored.get("learner", "dqn")
    if learner is not None and learner != trained:
        raise UserError(
            f"this session folder was trained with --learner {trained}, not {learner}: its "
            f"networks cannot be handed to another learner; leave --learner out to resume it, "
            "or give a new --session folder"
        )
    return trained


def listener_gate(learner: str) -> float | str:
    """The page's confidence gate for ``learner``: a feedback learner's threshold
    (:data:`voicereward.rl.teaching.LEARNER_MIN_CONFIDENCE`: it loses more by a dropped
    feedback than by a wrong sign), or the library's calibrated gate for the paper's DQN."""
    return "calibrated" if learner == "dqn" else LEARNER_MIN_CONFIDENCE


@dataclass(frozen=True)
class UploadTiming:
    """When an utterance was spoken, as its upload tells it.

    :param arrival: when the upload arrived, by the session's clock (``time.monotonic``)
    :param recorded_ago: seconds from the clip's first sample to the upload being sent
        (the page's clock); None: unknown
    :param shown_ago: seconds from the page showing the waiting step to the upload being sent
        (the page's clock); None: unknown
    """

    arrival: float
    recorded_ago: float | None = None
    shown_ago: float | None = None

    @classmethod
    def from_query(cls, arrival: float, params: Any) -> UploadTiming:
        """From an upload's ``recorded_ms_ago`` and ``shown_ms_ago`` query parameters
        (milliseconds, optional); :class:`UserError` for one that is not a fitting number."""

        def seconds(name: str) -> float | None:
            raw = params.get(name)
            if raw is None or raw == "":
                return None
            try:
                value = float(raw) / 1000.0
            except ValueError:
                value = math.nan
            if not 0.0 <= value <= MAX_AGE_SECONDS:  # also refuses nan
                raise UserError(f"{name} must be a number of milliseconds in [0, 3600000]")
            return value

        return cls(arrival, seconds("recorded_ms_ago"), seconds("shown_ms_ago"))


def speech_onset(samples: np.ndarray) -> float:
    """Seconds from a 16 kHz clip's start to its first frame of speech (Silero VAD, the
    threshold every ASR engine uses); 0.0 when it finds none or cannot run."""
    from voicereward.speech.vad import DEFAULT_DETECTOR, FRAME_SAMPLES, speech_probabilities

    try:
        probabilities = speech_probabilities(samples)
    except UserError:  # no VAD installed: the recording's start is the best stamp there is
        return 0.0
    speech = np.flatnonzero(probabilities >= DEFAULT_DETECTOR.threshold)
    return float(speech[0] * FRAME_SAMPLES / SAMPLE_RATE) if speech.size else 0.0


@dataclass
class ShownStep:
    """A step the page showed: its id, image index, action and end (session clock)."""

    step: int
    obs: int
    action: int
    end: float


class SpeechClock:
    """The steps shown lately and the start of speech of each utterance (module docstring).

    :param credit: the credit window
    :param clock: the session's clock (seconds; replaceable in tests)
    :param onset: ``samples -> seconds`` to the onset of speech in a clip
    """

    def __init__(
        self,
        credit: CreditWindow = DEFAULT_SPEECH_WINDOW,
        clock: Callable[[], float] = time.monotonic,
        onset: Callable[[np.ndarray], float] = speech_onset,
    ) -> None:
        self.credit, self.clock, self.onset = credit, clock, onset
        self.shown: deque[ShownStep] = deque(maxlen=32)
        self.delays: deque[float] = deque(maxlen=KEPT_DELAYS)

    def show(self, step: int, obs: int, action: int) -> None:
        """The step starts waiting: the page will show it now."""
        now = self.clock()
        recent = [s for s in self.shown if s.step != step and now - s.end <= self.credit.horizon]
        self.shown.clear()
        self.shown.extend([*recent, ShownStep(step, obs, action, now)])

    def time(
        self,
        step: int,
        clip_seconds: float,
        onset: float,
        timing: UploadTiming | None,
        heard: float,
    ) -> dict[str, Any]:
        """When the utterance about the waiting ``step`` began, and its delay.

        :param clip_seconds: the clip's length
        :param onset: seconds from the clip's start to the speech in it (:func:`speech_onset`)
        :param timing: what the upload says of when it was recorded (None: nothing)
        :param heard: when its transcript arrived (session clock)
        :return: ``speech_stamp`` (``"page"`` or ``"arrival"``), ``delay`` (seconds from the
            step's end to the start of speech) and ``speech_start`` (session clock)
        """
        arrival = timing.arrival if timing is not None else heard
        waiting = self._find(step)
        if waiting is not None and timing is not None and timing.shown_ago is not None:
            # the page's own stamp, kept within what is possible: not before the step waited
            waiting.end = min(max(waiting.end, arrival - timing.shown_ago), arrival)
        if timing is not None and timing.recorded_ago is not None:
            stamp, start = "page", arrival - timing.recorded_ago + onset
        else:  # stamped by arrival: back by the clip's length and the recognition time
            recognition = max(heard - arrival, 0.0)
            stamp, start = "arrival", speech_start(heard, clip_seconds, recognition) + onset
        delay = None if waiting is None else round(start - waiting.end, 3)
        return {"speech_stamp": stamp, "delay": delay, "speech_start": start}

    def weights(self, step: int, start: float) -> list[dict[str, Any]]:
        """The credit of a feedback about the waiting ``step`` begun at ``start``: each
        credited step's id, image index, action and weight (module docstring, point 3)."""
        shown = list(self.shown)
        weights = self.credit.event_weights(np.array([s.end for s in shown]), start)
        if not weights.sum() > 0:
            weights = np.array([1.0 if s.step == step else 0.0 for s in shown])
        return [
            {"step": s.step, "obs": s.obs, "action": s.action, "weight": round(float(w), 6)}
            for s, w in zip(shown, weights, strict=True)
            if w > 0
        ]

    def _find(self, step: int) -> ShownStep | None:
        return next((s for s in reversed(self.shown) if s.step == step), None)


class _Scores:
    """What grading asks of a policy: ``q_values`` whose argmax is its greedy action."""

    def __init__(self, score: Callable[[torch.Tensor], torch.Tensor]) -> None:
        self.q_values = score


class LiveTeacher:
    """The feedback learner of a live session, and what it needs to act and to be saved.

    :param name: ``"tamer"`` or ``"shaping"``
    :param inputs: the session's preprocessed training bank (what observations index)
    :param config: the session's configuration (seed, network, task, epsilon)
    """

    def __init__(self, name: str, inputs: torch.Tensor, config: DQNConfig) -> None:
        if name not in TRAINER_ONLY_EPSILON:
            raise UserError(f"no feedback learner {name!r}; use tamer or shaping")
        self.name = name
        self.has_reward = config.task.reward_mode != "none"
        teach = TeachConfig(learner=name, seed=config.seed, network=config.network)
        self.learner = make_learner(teach, inputs)
        self.epsilon = config.epsilon if self.has_reward else TRAINER_ONLY_EPSILON[name]
        self._graded: tuple[ImageBank, torch.Tensor] | None = None

    def scores(self, inputs: torch.Tensor, q_network: QNetwork) -> torch.Tensor:
        """The learner's action scores (on ``Q`` too where the task has a reward)."""
        q_values = q_network.q_values(inputs) if self.has_reward else None
        return self.learner.scores(inputs, q_values)

    def act(
        self, inputs: torch.Tensor, obs: int, q_network: QNetwork, rng: np.random.Generator
    ) -> int:
        """The robot's action on image ``obs``: exploration, else the learner's choice."""
        if rng.random() < self.epsilon:
            return int(rng.integers(len(STATES)))
        with torch.no_grad():
            row = self.scores(inputs[obs : obs + 1], q_network)[0]
        return self.learner.choose(row, rng)

    def accuracy(self, q_network: QNetwork, bank: ImageBank, task: TableTaskConfig) -> dict:
        """The greedy policy's per-state accuracy on ``bank`` (preprocessed once)."""
        if self._graded is None or self._graded[0] is not bank:
            self._graded = (bank, q_network.preprocess(torch.from_numpy(np.array(bank.images))))
        policy = _Scores(lambda batch: self.scores(batch, q_network))
        return state_accuracy(policy, self._graded[1], bank.labels, task, preprocessed=True)

    def apply(self, event: dict[str, Any]) -> None:
        """Learn from a logged, applied feedback with its logged credit; a correction or
        hold (its ``intent`` and ``advice``) reaches the learner as advice, the sets of
        actions it names for each credited step's action (:func:`advised_sets`), as the
        teaching loop gives them (:mod:`voicereward.rl.teaching`). Only applied feedback
        comes here: what the gate withheld is never advice."""
        credit = event.get("credit") or []
        if credit:
            actions = [c["action"] for c in credit]
            advised = advised_sets(event.get("intent"), event.get("advice"), actions)
            self.learner.feedback(
                [c["obs"] for c in credit],
                actions,
                float(event["reward"]),
                [c["weight"] for c in credit],
                advised=advised,
            )

    @property
    def consistency(self) -> float | None:
        """Policy shaping's estimate of the person's consistency (None for TAMER)."""
        return getattr(self.learner, "consistency", None)

    def state_dict(self) -> dict[str, Any]:
        """Everything the checkpoint keeps of the learner (tensors and plain values)."""
        learner, replay = self.learner, self.learner.replay
        return {
            "name": self.name,
            "model": learner.model.state_dict(),
            "optimizer": learner.optimizer.state_dict(),
            "updates": learner.updates,
            "counts": [getattr(learner, k, 0) for k in ("feedbacks", "consistent", "inconsistent")],
            "replay": {
                "observations": replay.observations,
                "actions": replay.actions,
                "values": replay.values,
                "weights": replay.weights,
                "size": replay.size,
                "position": replay.position,
                "rng": replay.rng.bit_generator.state,
            },
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`'s output."""
        learner, replay = self.learner, self.learner.replay
        learner.model.load_state_dict(state["model"])
        learner.optimizer.load_state_dict(state["optimizer"])
        learner.updates = state["updates"]
        if hasattr(learner, "feedbacks"):
            learner.feedbacks, learner.consistent, learner.inconsistent = state["counts"]
        saved = state["replay"]
        for key in ("observations", "actions", "values", "weights"):
            getattr(replay, key).copy_(saved[key])
        replay.size, replay.position = saved["size"], saved["position"]
        replay.rng.bit_generator.state = saved["rng"]

    def save_weights(self, folder: Path) -> None:
        """The learner's network as ``<name>_network.safetensors`` (as the Q-network is)."""
        from safetensors.torch import save

        model = self.learner.model
        tensors = {k: v.detach().contiguous() for k, v in model.state_dict().items()}
        metadata = {"network": json.dumps(asdict(model.config)), "learner": self.name}
        write_atomic(folder / f"{self.name}_network.safetensors", save(tensors, metadata=metadata))
