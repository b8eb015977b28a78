"""A live training session: the paper's DQN stepped one transition at a time, waiting for a
person's spoken feedback.

The loop is Algorithm 1 as :func:`voicereward.rl.dqn.train` runs it (same network, optimizer,
seeds, epsilon-greedy, TD target and MSE loss of :mod:`voicereward.rl.td`, one gradient step
per transition, target sync every ``target_sync_steps`` steps, grading of
:mod:`voicereward.rl.evaluation`), with the Consec-VF schedule of section 4.2 made live:

- while fewer than ``voice_feedbacks`` (the *feedback budget*, 100) feedbacks have been
  applied, the first step of every episode *waits*: the person sees the table before and
  after the robot's action and speaks; the feedback value ``f_t`` is added to the
  environment's reward before the gradient step (``r_t <- r_t + f_t``);
- a wait (:class:`voicereward.live.waiting.StepWait`) ends with an understood feedback (it
  is applied and counts against the budget), with *skip*, or after ``wait_seconds`` (both go
  on with the environment's reward alone, as the paper does for feedback that was not
  understood). Speech that was not understood is recorded but leaves the step waiting, so
  the person can say it again;
- once the budget is spent, training runs on at full speed to ``episodes`` episodes.

If every wait gets the feedback :class:`voicereward.rl.feedback.OracleTrainer` would give, the
session computes exactly the weights of ``dqn.train`` with the ``consec`` schedule (a test
checks this).

**Feedback learners** (``learner="tamer"`` or ``"shaping"``, :mod:`voicereward.live.teacher`):
the robot acts from the learner, every step waits while the budget lasts, the feedback trains
the learner (credited to the steps shown by the start of speech) instead of being added to the
reward, and the Q-network learns from the environment's reward only where the task has one.
Every session measures each feedback's delay from the step's end to the start of speech.

**Recording and resuming** (:mod:`voicereward.live.record`): each feedback is logged with its
audio before it is used; the training state is checkpointed when a step starts waiting
(with that step), every ``checkpoint_seconds`` and on stop. On restart the checkpoint is
loaded and a step that was waiting is resolved by the log if its feedback, skip or timeout
was logged (the update is replayed exactly: the RNG states are in the checkpoint), or waits
again. So nothing a person said is lost, and a resumed session goes on where it stopped.

**A full disk** is not a crash: an upload whose audio or event cannot be written is refused
with its ``OSError`` (the page's server answers 507) and leaves nothing behind; when the
training state cannot be saved the training thread stalls (status ``stalled``, the reason in
``error``), retries every :data:`~voicereward.live.checkpoints.SAVE_RETRY_SECONDS`, and
goes on once it could save, from where it was: it never trains ahead of what is saved
(:mod:`voicereward.live.checkpoints` holds the saving, restoring and stalling).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from itertools import pairwise
from typing import Any

import numpy as np
import torch

from voicereward.errors import UserError
from voicereward.live.checkpoints import CONFIG_VERSION, Checkpoints, Counters
from voicereward.live.record import SessionRecord
from voicereward.live.teacher import LiveTeacher, SpeechClock, UploadTiming, resolve_learner
from voicereward.live.waiting import FeedbackResult, PageControls, StepWait
from voicereward.reward.pipeline import Feedback
from voicereward.rl.dqn import (
    DQNConfig,
    NetworkConfig,
    QNetwork,
    make_optimizer,
    sync_target,
)
from voicereward.rl.env import (
    ACTIONS,
    ImageConfig,
    RewardTable,
    TableBalancingEnv,
    TableTaskConfig,
    load_images,
)
from voicereward.rl.evaluation import is_converged, state_accuracy
from voicereward.rl.images import STATES
from voicereward.rl.td import transition_loss
from voicereward.speech.audio import SAMPLE_RATE, AudioError, load_audio

log = logging.getLogger(__name__)

Listener = Callable[[np.ndarray, int], Feedback]
"""Turns an utterance (16 kHz mono float32 samples, rate) into a :class:`Feedback` record;
a :class:`voicereward.reward.pipeline.VoiceFeedback` is one."""


@dataclass(frozen=True)
class LiveOptions:
    """How a run of a session behaves; none of it changes what the agent learns.

    :param wait_seconds: how long a step waits for feedback before going on without it;
        0 waits until feedback or skip
    :param hold_seconds: pressing push-to-talk (and processing the upload) stops the wait's
        clock for at most this long, so speech is not cut off by the timeout
    :param max_utterance_seconds: longer uploads are refused
    :param max_utterances_per_step: uploads stored for one waiting step; later ones are
        refused (the person can still skip)
    :param max_utterances: uploads stored in the session folder in all; later ones are refused
    :param checkpoint_seconds: save the training state at least this often while running
    :param eval_seconds: evaluate the greedy policy at most this often while running fast
        (it is also evaluated whenever a step starts waiting, and at the end)
    :param start_paused: begin paused (the page's pause button resumes)
    """

    wait_seconds: float = 30.0
    hold_seconds: float = 20.0
    max_utterance_seconds: float = 10.0
    max_utterances_per_step: int = 20
    max_utterances: int = 5000
    checkpoint_seconds: float = 5.0
    eval_seconds: float = 5.0
    start_paused: bool = False


def live_config(**overrides: Any) -> DQNConfig:
    """A new session's training configuration: Table 3's defaults, the ``consec`` schedule,
    and ``overrides`` (``optimizer``, ``seed``, ``episodes``, ``voice_feedbacks``...)."""
    return DQNConfig(**{"feedback": "consec", **overrides})


def config_from_dict(data: dict[str, Any]) -> DQNConfig:
    """Rebuild a :class:`DQNConfig` from ``dataclasses.asdict`` output (JSON round trip)."""
    task = dict(data["task"])
    task["rewards"] = RewardTable(**task["rewards"])
    task["images"] = ImageConfig(**task["images"])
    task["state_levels"] = tuple(task["state_levels"])
    task["action_levels"] = tuple(task["action_levels"])
    network = dict(data["network"])
    network["channels"] = tuple(network["channels"])
    return DQNConfig(
        **data | {"task": TableTaskConfig(**task), "network": NetworkConfig(**network)}
    )


def resolve_config(stored: dict[str, Any] | None, overrides: dict[str, Any]) -> DQNConfig:
    """The configuration to run: a stored session's, or a new one from ``overrides``.

    :param stored: the session folder's ``session.json`` content, None for a new session
    :param overrides: top-level :class:`DQNConfig` fields the user asked for
    :raises UserError: when an override contradicts the stored session
    """
    if stored is None:
        return live_config(**overrides)
    config = config_from_dict(stored["dqn"])
    clashes = [
        f"{name}={value!r} (the session has {getattr(config, name)!r})"
        for name, value in overrides.items()
        if getattr(config, name) != value
    ]
    if clashes:
        raise UserError(
            "this session folder was started with other settings: "
            + ", ".join(clashes)
            + "; leave those options out to resume it, or give a new --session folder"
        )
    return config


@dataclass
class Transition:
    """One step of the robot, as the person sees it while it waits for feedback.

    ``step`` is the session-wide index of the transition (also its id in the event log);
    ``obs``/``next_obs`` index the training image bank.
    """

    step: int
    episode: int
    t: int
    obs: int
    action: int
    env_reward: float
    next_obs: int
    terminated: bool
    truncated: bool
    state: str
    next_state: str
    target_reached: bool
    undefined: bool

    def view(self) -> dict[str, Any]:
        """What the page shows of it."""
        return asdict(self) | {"action_name": ACTIONS[self.action]}


class NotAccepted(UserError):
    """An upload the session does not take: its step is not waiting, or a cap is reached."""


class LiveSession(Checkpoints, PageControls):
    """A DQN that learns from a person's voice, one transition at a time, in its own thread.

    :param folder: the session folder (created, or resumed when it holds a session)
    :param listener: utterance -> :class:`Feedback` (the same pipeline as the simulated
        trainer: a :class:`voicereward.reward.pipeline.VoiceFeedback`)
    :param overrides: :class:`DQNConfig` fields for a new session; for an existing one they
        must agree with the stored configuration
    :param options: waiting, limits and checkpoint cadence of this run
    :param learner: one of :data:`~voicereward.live.teacher.LIVE_LEARNERS` for a new session
        (default ``dqn``); an existing one must have been trained by it
        (:mod:`voicereward.live.teacher`: with ``tamer`` or ``shaping`` every step waits for
        feedback while the budget lasts, and feedback is credited by the start of speech)
    """

    def __init__(
        self,
        folder: str,
        listener: Listener,
        overrides: dict[str, Any] | None = None,
        options: LiveOptions | None = None,
        learner: str | None = None,
    ) -> None:
        self.record = SessionRecord(folder)
        self.listener = listener
        self.options = options or LiveOptions()
        stored = self.record.load_config()
        self.config = resolve_config(stored, overrides or {})
        self.learner = resolve_learner(stored, learner)
        self.budget = self.config.voice_feedbacks

        config = self.config
        self.images = load_images(config.task.images)
        self.env = TableBalancingEnv(config.task, split="train", images=self.images)
        torch.manual_seed(config.seed)
        self.explore_rng = np.random.default_rng([config.seed, 1])
        self.q_network = QNetwork(config.network)
        self.target_network = QNetwork(config.network)
        sync_target(self.target_network, self.q_network)
        self.optimizer = make_optimizer(
            config.optimizer, self.q_network.parameters(), config.learning_rate
        )
        # the bank is fixed: preprocess it once, as dqn.train does
        self.inputs = self.q_network.preprocess(torch.from_numpy(np.array(self.env.bank.images)))
        self.teacher = (
            None if self.learner == "dqn" else LiveTeacher(self.learner, self.inputs, config)
        )
        self.speech = SpeechClock()  # when each step was shown and each utterance began
        self._graded_at = -1  # feedback_applied at the last grading of a teacher's policy
        self.counters = Counters()
        self.resumed = self._load_checkpoint()

        # pause, hold, skip and timeout of the waiting step; its lock guards all of the state
        self._wait = StepWait(
            self.record.append_event,
            self.options.wait_seconds,
            self.options.hold_seconds,
            paused=self.options.start_paused,
        )
        self._lock = self._wait.lock
        self._status = "paused" if self.options.start_paused else "starting"
        self._error: str | None = None
        self._stalled_from: str | None = None  # the status before a save failed
        self._heard_for_step = 0  # utterances stored for the waiting step
        self._last_feedback: dict[str, Any] | None = None
        self._thread: threading.Thread | None = None
        if stored is None:  # only once the settings proved usable: a folder must reopen
            stored = {"version": CONFIG_VERSION, "dqn": asdict(self.config)}
            self.record.save_config(stored | {"learner": self.learner})

    # -- control (any thread) ---------------------------------------------------------------

    def start(self) -> None:
        """Start the training thread."""
        self._thread = threading.Thread(target=self._run, name="live-trainer", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 30.0) -> None:
        """Stop at the next step boundary (a waiting step stays waiting) and save the state."""
        self._wait.stop()
        if self._thread is not None:
            self._thread.join(timeout)

    def give_feedback(
        self, step: int, audio: bytes, timing: UploadTiming | None = None
    ) -> FeedbackResult:
        """Hear an uploaded utterance about the waiting ``step`` and apply it.

        Refused unstored (:class:`NotAccepted`) when ``step`` is not waiting or a cap on
        stored utterances is reached. The audio is validated
        (:class:`voicereward.speech.audio.AudioError` for anything that is not usable audio, too
        long or too large to decode), stored in the session folder, and turned into feedback by the
        listener. The event is logged before the trainer can use it, with the delay from the
        step's end to the start of speech (``timing``: what the page says of when it showed
        the step and began to record; :class:`~voicereward.live.teacher.SpeechClock`) and,
        for a feedback learner, the credit of each step.
        """
        self._admit(step)
        try:
            samples = load_audio(audio, max_seconds=self.options.max_utterance_seconds)
        except AudioError as exc:
            self._wait.release_hold()
            reason = getattr(exc.__cause__, "error_string", None)  # libsndfile's own words
            if reason is None:
                raise
            raise AudioError(
                f"the upload is not audio ({reason.rstrip('.')}): record with the button, "
                "or send a WAV, FLAC or OGG file"
            ) from exc
        with self._lock:
            self._admit(step)  # it may have stopped waiting while the audio was decoded
            self._heard_for_step += 1
            try:
                audio_name = self.record.save_utterance(samples, SAMPLE_RATE)
            except OSError:  # a full disk: nothing was stored; the step still waits
                self._heard_for_step -= 1
                self._wait.release_hold()
                raise
        feedback = self.listener(samples, SAMPLE_RATE)
        heard, onset = self.speech.clock(), self.speech.onset(samples)
        with self._lock:
            waiting, applied, message = self._wait.judge(step, feedback)
            transition = self._wait.item
            timed = {"speech_stamp": None, "delay": None}
            if waiting:
                clip = len(samples) / SAMPLE_RATE
                timed = self.speech.time(step, clip, onset, timing, heard)
                if applied and self.teacher is not None:
                    timed["credit"] = self.speech.weights(step, timed["speech_start"])
            timed.pop("speech_start", None)  # the session's clock: meaningless in the log
            event = {
                "type": "feedback",
                "step": step,
                "episode": transition.episode if waiting else None,
                "t": transition.t if waiting else None,
                # the sign the task's outcome asks for (an oracle's): the label of the clip
                # when the session is exported for `voicereward eval`
                "target_reached": transition.target_reached if waiting else None,
                "applied": applied,
                "audio": audio_name,
                "transcript": feedback.transcript,
                "score": feedback.score,
                "reward": feedback.reward,
                "reason": feedback.reason,
                "confidence": feedback.confidence,
                # what was understood (logged also when not applied); a feedback learner
                # takes a correction or hold as advice (voicereward.live.teacher)
                "intent": feedback.intent,
                "advice": feedback.advice,
                "intent_confidence": feedback.intent_confidence,
                "asr_engine": feedback.asr_engine,
                "sentiment_model": feedback.sentiment_model,
                "seconds": feedback.seconds,
                **timed,
            }
            try:
                logged = self.record.append_event(event)
            except OSError:  # not logged, so not used: drop its audio, the step still waits
                self.record.drop_utterance(audio_name)
                self._heard_for_step -= 1
                self._wait.release_hold()
                raise
            if applied:  # logged before the trainer can use it
                self._wait.resolve(logged)
            else:
                self._wait.release_hold()  # the person may speak again within the wait
            if timed["delay"] is not None:
                self.speech.delays.append(timed["delay"])
            result = FeedbackResult(step, applied, feedback, audio_name, message, timed)
            self._last_feedback = result.to_dict()
        return result

    def admit_upload(self, step: int) -> None:
        """Refuse (:class:`NotAccepted`) an upload for ``step`` unless that step waits and
        the caps leave room: what the server checks before it reads the upload's body."""
        self._admit(step, hold=False)

    def _admit(self, step: int, hold: bool = True) -> None:
        """Refuse an upload for ``step`` unless it waits and the caps leave room; hold it."""
        with self._lock:
            if not self._wait.is_waiting(step):
                raise NotAccepted(f"step {step} is not waiting for feedback; nothing was stored")
            if self._heard_for_step >= self.options.max_utterances_per_step:
                raise NotAccepted(
                    f"step {step} already has {self._heard_for_step} recordings, the most one "
                    "step keeps: skip it"
                )
            if self.record.utterances >= self.options.max_utterances:
                raise NotAccepted(
                    f"this session folder holds {self.record.utterances} recordings, the most "
                    "it keeps: go on with skip, or start a new --session folder"
                )
            if hold:
                self._wait.hold(step)

    def snapshot(self, max_points: int = 300) -> dict[str, Any]:
        """Everything the page shows, JSON-ready."""
        with self._lock:
            c = self.counters
            waiting = self._wait.item
            accuracy = c.evaluations[-1] if c.evaluations else None
            return {
                "status": self._status,
                "error": self._error or self._wait.log_error,
                "paused": self._wait.paused,
                "episode": c.episode,
                "episodes": self.config.episodes,
                "steps": c.steps,
                "total_reward": c.total_reward,
                "feedback_sum": c.feedback_sum,
                "feedback_applied": c.feedback_applied,
                "feedback_budget": self.budget,
                "feedback_remaining": self.budget - c.feedback_applied,
                "waiting": waiting.view() if waiting else None,
                "wait_seconds": self.options.wait_seconds,
                "wait_left": self._wait.seconds_left(),
                "last_step": c.last,
                "last_feedback": self._last_feedback,
                "accuracy": accuracy,
                "threshold": self.config.convergence_threshold,
                "loss": _downsample(c.episode_losses, max_points),
                "accuracy_history": [
                    [e["episode"], e["mean"]] for e in c.evaluations[-max_points:]
                ],
                "optimizer": self.config.optimizer,
                "seed": self.config.seed,
                "resumed": self.resumed,
                "max_utterance_seconds": self.options.max_utterance_seconds,
                "learner": self.learner,
                "reward_mode": self.config.task.reward_mode,
                "consistency": self.teacher.consistency if self.teacher else None,
                "delays": list(self.speech.delays),
            }

    def image(self, index: int) -> np.ndarray:
        """Training image ``index`` (uint8 HWC); :class:`IndexError` when out of range."""
        if not 0 <= index < len(self.env.bank):
            raise IndexError(index)
        return self.env.bank.images[index]

    # -- the training thread ----------------------------------------------------------------

    def _run(self) -> None:
        previous_threads = torch.get_num_threads()
        torch.set_num_threads(self.config.torch_threads)
        last_checkpoint = last_eval = time.monotonic()
        try:
            if self.counters.pending is not None:
                self._finish_pending()
            while not self._stopped() and not self._done():
                if self._wait_while_paused():
                    continue
                self._step()
                now = time.monotonic()
                if now - last_eval >= self.options.eval_seconds:
                    self._evaluate()
                    last_eval = time.monotonic()
                if now - last_checkpoint >= self.options.checkpoint_seconds:
                    self._save_checkpoint()
                    last_checkpoint = now
            if self._done():
                self._evaluate()
                self._durably(self._save_weights)
                self._set_status("finished")
            else:
                self._set_status("stopped")
        except Exception as exc:  # shown on the page; the state is still saved below
            log.exception("live training failed")
            with self._lock:
                self._status, self._error = "error", f"{type(exc).__name__}: {exc}"
        finally:
            self._save_checkpoint()  # once only when stopping: a failure is reported, not raised
            torch.set_num_threads(previous_threads)

    def _done(self) -> bool:
        """All episodes run; or, where a feedback learner is the only teacher (no reward),
        every feedback given: nothing more can be learned."""
        c = self.counters
        taught = self.teacher is not None and not self.teacher.has_reward
        return c.episode >= self.config.episodes or (taught and c.feedback_applied >= self.budget)

    def _stopped(self) -> bool:
        with self._lock:
            return self._wait.stopping

    def _set_status(self, status: str) -> None:
        with self._lock:
            self._status = status

    def _wait_while_paused(self) -> bool:
        """Block while paused (saving the state once); True if it paused at all."""
        with self._lock:
            if not self._wait.paused or self._wait.stopping:
                return False
            self._status = "paused"
        self._save_checkpoint()
        self._wait.until_resumed()
        return True

    def _step(self) -> None:
        """One transition of Algorithm 1, waiting for feedback where the schedule asks."""
        c, env = self.counters, self.env
        with self._lock:
            if self._status in ("starting", "paused") and not self._wait.paused:
                self._status = "running"
        if not c.in_episode:
            _, info = env.reset(seed=self.config.seed if c.episode == 0 else None)
            c.obs, c.t, c.in_episode = info["image_index"], 0, True
            c.episode_loss_sum, c.episode_loss_count = 0.0, 0
        # epsilon-greedy; these Q-values are also the prediction the gradient step trains
        q_values = self.q_network.q_values(self.inputs[c.obs : c.obs + 1])
        if self.teacher is not None:  # the feedback learner's choice (voicereward.live.teacher)
            action = self.teacher.act(self.inputs, c.obs, self.q_network, self.explore_rng)
        elif self.explore_rng.random() < self.config.epsilon:
            action = int(self.explore_rng.integers(len(STATES)))
        else:
            action = int(q_values.argmax())
        _, reward, terminated, truncated, info = env.step(action)
        transition = Transition(
            step=c.steps,
            episode=c.episode,
            t=c.t,
            obs=c.obs,
            action=action,
            env_reward=reward,
            next_obs=info["image_index"],
            terminated=terminated,
            truncated=truncated,
            state=STATES[int(self.env.bank.labels[c.obs])],
            next_state=info["state"],
            target_reached=info["target_reached"],
            undefined=info["undefined"],
        )
        # Consec-VF waits on each episode's first step; a feedback learner on every step
        if c.feedback_applied < self.budget and (c.t == 0 or self.teacher is not None):
            c.pending = asdict(transition)
            self._save_checkpoint()
            resolution = self._await(transition)
            if resolution is None:  # stopping: the step stays pending in the checkpoint
                return
            self._learn(transition, q_values, resolution)
        else:
            self._learn(transition, q_values, None)

    def _finish_pending(self) -> None:
        """Resume a step that was waiting: replay its logged resolution, or wait again."""
        transition = Transition(**self.counters.pending)
        # the network has not changed since the step was taken: recompute its prediction
        q_values = self.q_network.q_values(self.inputs[transition.obs : transition.obs + 1])
        resolution = self._logged_resolution(transition.step)
        if resolution is None:
            resolution = self._await(transition)
            if resolution is None:
                return
        self._learn(transition, q_values, resolution)

    def _logged_resolution(self, step: int) -> dict[str, Any] | None:
        """The feedback, skip or timeout the log holds for ``step``, if any."""
        for event in self.record.events():
            if event.get("step") != step:
                continue
            if event["type"] in ("skip", "timeout") or event.get("applied"):
                return event
        return None

    def _await(self, transition: Transition) -> dict[str, Any] | None:
        """Wait for the step's feedback, skip or timeout; None when the session stops."""
        if self.teacher is None or self._graded_at != self.counters.feedback_applied:
            self._evaluate()
        with self._lock:
            self._heard_for_step = 0
            self.speech.show(transition.step, transition.obs, transition.action)
            try:
                fields = {"episode": transition.episode}  # in the skip and timeout events
                return self._wait.wait(transition.step, transition, fields, self._show_wait)
            finally:
                if not self._wait.stopping:
                    self._status = "running"

    def _show_wait(self, paused: bool) -> None:
        self._status = "paused" if paused else "waiting"

    def _learn(
        self, transition: Transition, q_values: torch.Tensor, resolution: dict[str, Any] | None
    ) -> None:
        """Add the feedback, take one TD step, move the counters (steps 3-6 of Algorithm 1);
        a feedback learner learns from the feedback instead, the TD step on the environment's
        reward only where it has one."""
        c = self.counters
        reward = transition.env_reward
        value = resolution.get("reward") if resolution and resolution.get("applied") else None
        loss_value = None
        if self.teacher is not None:
            if value is not None:
                self.teacher.apply(resolution)
            if self.teacher.has_reward:
                loss_value = self._td_step(transition, q_values, reward)
        else:
            if value is not None:
                reward += value
            loss_value = self._td_step(transition, q_values, reward)
        with self._lock:
            c.pending = None
            c.steps += 1
            c.t += 1
            c.total_reward += reward
            if loss_value is not None:
                c.episode_loss_sum += loss_value
                c.episode_loss_count += 1
            if value is not None:
                c.feedback_applied += 1
                c.feedback_sum += value
            c.last = transition.view() | {
                "feedback": value,
                "reward": reward,
                "loss": loss_value,
                "resolution": resolution["type"] if resolution else None,
            }
            if c.steps % self.config.target_sync_steps == 0:
                sync_target(self.target_network, self.q_network)
            if transition.terminated or transition.truncated:
                if c.episode_loss_count:
                    c.episode_losses.append(c.episode_loss_sum / c.episode_loss_count)
                c.episode += 1
                c.in_episode = False
            else:
                c.obs = transition.next_obs

    def _td_step(self, transition: Transition, q_values: torch.Tensor, reward: float) -> float:
        """One gradient step of the Q-network on the transition's TD error; the loss."""
        next_input = self.inputs[transition.next_obs : transition.next_obs + 1]
        loss = transition_loss(
            q_values,
            transition.action,
            reward,
            transition.terminated,
            next_input,
            self.target_network,
            self.config.gamma,
        )
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        return loss.item()

    def _evaluate(self) -> None:
        """Greedy-policy accuracy on the held-out images, appended to the chart history."""
        test, task = self.images.test, self.config.task
        if self.teacher is None:
            accuracy = state_accuracy(self.q_network, test.images, test.labels, task)
        else:
            accuracy = self.teacher.accuracy(self.q_network, test, task)
            self._graded_at = self.counters.feedback_applied
        with self._lock:
            self.counters.evaluations.append(
                {
                    "episode": self.counters.episode,
                    "steps": self.counters.steps,
                    "mean": float(np.mean(list(accuracy.values()))),
                    "per_state": accuracy,
                    "converged": is_converged(accuracy, self.config.convergence_threshold),
                }
            )


def _downsample(values: list[float], max_points: int) -> list[list[float]]:
    """``[episode, value]`` pairs, averaged in equal buckets down to ``max_points``."""
    if len(values) <= max_points:
        return [[i + 1, v] for i, v in enumerate(values)]
    edges = np.linspace(0, len(values), max_points + 1).astype(int)
    array = np.asarray(values)
    return [[int(end), float(array[start:end].mean())] for start, end in pairwise(edges)]
