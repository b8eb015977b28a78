"""The live trainer page as a feedback source for the VoiceFeedbackWrapper.

:class:`LiveFeedback` lets a person give the feedback of any environment, through the page of
``voicereward live`` (:mod:`voicereward.live.server`, served unchanged): on each step the
wrapper asks about, the page shows the step (the images before and after, when there are
images), the person holds the button and speaks, and the recognised feedback goes back to
the wrapper, which has been waiting in the RL loop's own thread. As in a live session:

- a wait ends with understood speech (applied), with *skip*, or after ``wait_seconds``
  (both: no feedback); speech that was not understood is recorded but leaves the step
  waiting, so the person can say it again;
- every utterance is saved with an event log line before it is used
  (:class:`voicereward.live.record.SessionRecord`), so nothing a person said is lost;
- *pause* on the page stops the wait's clock, and makes the next step wait for *resume*.

The waiting is a live session's own (:class:`voicereward.live.waiting.StepWait`).

**When.** Each feedback is timed as a live session times it (:mod:`voicereward.live.teacher`):
:attr:`LiveFeedback.last_timing` says when the page showed the last step asked about and when
the person began to speak about it, by ``time.monotonic()``, for an agent that credits
feedback in time (:class:`voicereward.rl.agent.FeedbackAgent`); the page shows the delay.

The object offers the methods the page's server calls on a session (``snapshot``,
``image``, ``give_feedback``, ``hold``, ``skip``, ``pause``, ``start``, ``stop``); the agent
and its training stay the caller's.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

import numpy as np

from voicereward.live.record import SessionRecord
from voicereward.live.teacher import SpeechClock, UploadTiming
from voicereward.live.waiting import FeedbackResult, PageControls, StepWait
from voicereward.reward.pipeline import Feedback
from voicereward.rl.wrappers import Step, no_feedback
from voicereward.speech.audio import SAMPLE_RATE, AudioError, load_audio

Images = Callable[[Step], tuple[np.ndarray | None, np.ndarray | None]]
"""``step -> (image before, image after)``, uint8 HWC arrays or None."""

KEPT_IMAGES = 64
"""Images of recent steps the page can still fetch."""


def observation_images(step: Step) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The observations themselves when they are RGB images (uint8 HWC), else none."""

    def image(observation: Any) -> np.ndarray | None:
        array = np.asarray(observation)
        is_rgb = array.dtype == np.uint8 and array.ndim == 3 and array.shape[-1] == 3
        return array if is_rgb else None

    return image(step.observation), image(step.next_observation)


class LiveFeedback(PageControls):
    """A person's spoken feedback, through the live page, on the steps the wrapper asks about.

    :param folder: where utterances and the event log are saved (created if missing)
    :param listener: ``(samples, sample_rate) -> Feedback``; default the process-wide
        :func:`voicereward.reward.pipeline.shared_feedback` (loaded on the first utterance)
    :param wait_seconds: how long a step waits before going on without feedback; 0: until
        feedback or skip
    :param hold_seconds: pressing push-to-talk stops the wait's clock for at most this long
    :param max_utterance_seconds: longer uploads are refused
    :param images: what the page shows of a step; default :func:`observation_images`
    :param describe: ``step -> (before, after)`` texts shown beside the images; default the
        step's place in its episode
    :param budget: feedbacks the run will ask for, if known (shown on the page)
    """

    def __init__(
        self,
        folder: str,
        listener: Callable[[np.ndarray, int], Feedback] | None = None,
        wait_seconds: float = 30.0,
        hold_seconds: float = 20.0,
        max_utterance_seconds: float = 10.0,
        images: Images = observation_images,
        describe: Callable[[Step], tuple[str, str]] | None = None,
        budget: int | None = None,
    ) -> None:
        self.record = SessionRecord(folder)
        self._listener = listener
        self.wait_seconds = wait_seconds
        self.hold_seconds = hold_seconds
        self.max_utterance_seconds = max_utterance_seconds
        self.images = images
        self.describe = describe or _place_in_episode
        self.budget = budget
        self.applied = 0
        self.feedback_sum = 0.0
        # the waiting step (the page's view of it), pause, hold, skip and timeout
        self._wait = StepWait(self._log, wait_seconds, hold_seconds)
        self._lock = self._wait.lock
        self._frames: OrderedDict[int, np.ndarray] = OrderedDict()
        self._last_step: dict[str, Any] | None = None
        self._last_feedback: dict[str, Any] | None = None
        self._server: Any = None
        self._thread: threading.Thread | None = None
        self.speech = SpeechClock()
        self.last_timing: dict[str, Any] | None = None
        """The last step asked about: ``step`` (its index), ``shown`` (when the page showed
        it), ``speech_start`` (when the person began to speak about it, None without
        understood speech) and ``delay`` (their difference), seconds of ``time.monotonic()``."""

    @property
    def listener(self) -> Callable[[np.ndarray, int], Feedback]:
        if self._listener is None:
            from voicereward.reward.pipeline import shared_feedback

            self._listener = shared_feedback()
        return self._listener

    # -- serving the page -------------------------------------------------------------------

    def serve(self, host: str = "127.0.0.1", port: int = 8000) -> str:
        """Serve the page in a background thread; returns its address (with the token off
        loopback, see :mod:`voicereward.live.access`). :meth:`close` stops it."""
        import uvicorn

        from voicereward.live.access import AccessPolicy
        from voicereward.live.server import create_app, server_config

        access = AccessPolicy.for_host(host)
        app = create_app(self, access=access)
        self._server = uvicorn.Server(server_config(app, host, port))
        self._thread = threading.Thread(target=self._server.run, name="live-page", daemon=True)
        self._thread.start()
        return access.url(host, port)

    def close(self) -> None:
        """Stop the page's server (if serving) and release a waiting step without feedback."""
        self.stop()
        if self._server is not None:
            self._server.should_exit = True
            if self._thread is not None:
                self._thread.join(10)

    # -- the wrapper's side -----------------------------------------------------------------

    def __call__(self, step: Step) -> Feedback:
        """Show the step on the page and wait for the person's feedback (or skip, timeout)."""
        before, after = self.images(step)
        before_index = self._keep(2 * step.index, before)
        after_index = self._keep(2 * step.index + 1, after)
        state, next_state = self.describe(step)
        view = {
            "step": step.index,
            "episode": step.episode,
            "t": step.t,
            "obs": before_index,
            "next_obs": after_index,
            "action": _plain(step.action),
            "action_name": str(_plain(step.action)),
            "env_reward": step.reward,
            "state": state,
            "next_state": next_state,
            "target_reached": bool(step.info.get("target_reached", False)),
            "terminated": step.terminated,
            "truncated": step.truncated,
        }
        with self._lock:
            self._wait.until_resumed()  # paused: wait for resume first
            if self._wait.stopping:
                return no_feedback("the live page was closed")
            self.speech.show(step.index, -1, -1)
            shown = self.speech.shown[-1].end
            self.last_timing = {"step": step.index, "shown": shown, "speech_start": None}
            self.last_timing["delay"] = None
            try:
                outcome = self._wait.wait(step.index, view)
            finally:
                self._last_step = view
        if outcome is None:
            return no_feedback("the live page was closed")
        if isinstance(outcome, Feedback):  # understood speech (give_feedback resolved it)
            return outcome
        if outcome["type"] == "timeout":
            return no_feedback(f"no feedback within {self.wait_seconds:g} s")
        return no_feedback("skipped on the page")

    def _keep(self, index: int, image: np.ndarray | None) -> int | None:
        if image is None:
            return None
        with self._lock:
            self._frames[index] = np.ascontiguousarray(image)
            while len(self._frames) > KEPT_IMAGES:
                self._frames.popitem(last=False)
        return index

    def _log(self, event: dict[str, Any]) -> dict[str, Any]:
        return self.record.append_event(event)

    # -- the page's side (the session interface of voicereward.live.server) -----------------

    def start(self) -> None:
        """Nothing to start: the RL loop is the caller's (the server calls this on startup)."""

    def stop(self, timeout: float = 30.0) -> None:
        """Release a waiting step without feedback; later steps get none either."""
        self._wait.stop()

    def give_feedback(
        self, step: int, audio: bytes, timing: UploadTiming | None = None
    ) -> FeedbackResult:
        """Hear an uploaded utterance about ``step``; apply it if that step is waiting.

        ``timing`` says when the page showed the step and began to record
        (:class:`voicereward.live.teacher.UploadTiming`): the start of speech of
        :attr:`last_timing`.

        The audio is validated (:class:`AudioError` if not usable), saved, heard by the
        listener and logged before the waiting step can use it.
        """
        self.hold(step)
        try:
            samples = load_audio(audio, max_seconds=self.max_utterance_seconds)
        except AudioError:
            self._wait.release_hold()
            raise
        try:
            audio_name = self.record.save_utterance(samples, SAMPLE_RATE)
        except OSError:  # a full disk: nothing was stored
            self._wait.release_hold()
            raise
        feedback = self.listener(samples, SAMPLE_RATE)
        heard, onset = self.speech.clock(), self.speech.onset(samples)
        with self._lock:
            waiting, applied, message = self._wait.judge(step, feedback)
            timed: dict[str, Any] = {"speech_stamp": None, "delay": None}
            if waiting:
                clip = len(samples) / SAMPLE_RATE
                timed = self.speech.time(step, clip, onset, timing, heard)
            start = timed.pop("speech_start", None)
            event = {"type": "feedback", "step": step, "applied": applied, "audio": audio_name}
            event |= timed
            try:
                self._log(event | feedback.to_dict())
            except OSError:  # not logged, so not used: drop its audio
                self.record.drop_utterance(audio_name)
                self._wait.release_hold()
                raise
            if applied:
                self.applied += 1
                self.feedback_sum += feedback.reward
                shown = self.speech.shown[-1].end  # the page's stamp, where it sent one
                self.last_timing = {"step": step, "shown": shown, "speech_start": start}
                self.last_timing["delay"] = timed["delay"]
                self._wait.resolve(feedback)
            else:
                self._wait.release_hold()  # the person may speak again within the wait
            result = FeedbackResult(step, applied, feedback, audio_name, message, timed)
            self._last_feedback = result.to_dict()
        return result

    def snapshot(self, max_points: int = 300) -> dict[str, Any]:
        """What the page shows, JSON-ready (the fields of a live session's snapshot)."""
        with self._lock:
            waiting = self._wait.item
            status = "paused" if self._wait.paused else "waiting" if waiting else "running"
            if self._wait.stopping:
                status = "stopped"
            last = self._last_step
            return {
                "status": status,
                "error": self._wait.log_error,
                "paused": self._wait.paused,
                "episode": (waiting or last or {}).get("episode", 0),
                "episodes": "?",
                "steps": (waiting or last or {}).get("step", 0),
                "total_reward": self.feedback_sum,
                "feedback_sum": self.feedback_sum,
                "feedback_applied": self.applied,
                "feedback_budget": "?" if self.budget is None else self.budget,
                "feedback_remaining": "?" if self.budget is None else self.budget - self.applied,
                "waiting": waiting,
                "wait_seconds": self.wait_seconds,
                "wait_left": self._wait.seconds_left(),
                "last_step": last,
                "last_feedback": self._last_feedback,
                "accuracy": None,
                "threshold": None,
                "loss": [],
                "accuracy_history": [],
                "optimizer": "your agent",
                "seed": "-",
                "resumed": False,
                "max_utterance_seconds": self.max_utterance_seconds,
            }

    def image(self, index: int) -> np.ndarray:
        """A recent step's image (:class:`IndexError` when unknown or no longer kept)."""
        with self._lock:
            if index not in self._frames:
                raise IndexError(index)
            return self._frames[index]


def _place_in_episode(step: Step) -> tuple[str, str]:
    after = "episode over" if step.terminated or step.truncated else f"step {step.t + 1}"
    return f"episode {step.episode + 1}, step {step.t}", after


def _plain(value: Any) -> Any:
    """A numpy scalar or array as a JSON-ready value."""
    return value.tolist() if isinstance(value, np.generic | np.ndarray) else value
