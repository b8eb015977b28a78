"""A step waiting for a person's feedback on the live page: the one wait both live trainers use.

:class:`StepWait` is the waiting logic of :class:`voicereward.live.session.LiveSession` and of
:class:`voicereward.live.feedback_source.LiveFeedback`. The trainer's thread calls
:meth:`StepWait.wait` for one step at a time; the page's threads call :meth:`~StepWait.pause`,
:meth:`~StepWait.hold`, :meth:`~StepWait.skip`, :meth:`~StepWait.resolve` (understood
feedback) and :meth:`~StepWait.stop`:

- a wait ends with :meth:`~StepWait.resolve`, with *skip*, or after ``wait_seconds`` (skip
  and timeout are logged as events first); *stop* releases it with no outcome;
- *pause* stops the wait's clock (and :meth:`~StepWait.until_resumed` keeps the next step
  from starting); pressing push-to-talk (*hold*) stops it for at most ``hold_seconds``, so
  speech is not cut off by the timeout;
- a step is resolved once: afterwards it is no longer waiting, so a later feedback or skip for
  it is not applied.

Its :attr:`~StepWait.lock` (a re-entrant condition) is also its owner's lock, so the owner's
own state changes atomically with the wait's. :class:`PageControls` gives an owner the page's
pause, hold and skip buttons (what :mod:`voicereward.live.server` calls) over its wait;
:meth:`StepWait.judge` says what becomes of an utterance (:class:`FeedbackResult` reports it).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from voicereward.reward.pipeline import Feedback

LOG_RETRY_SECONDS = 2.0
"""How often a timeout that could not be logged (a full disk) is tried again."""

Log = Callable[[dict[str, Any]], dict[str, Any]]
"""Appends an event to the session folder's log and returns it as stored
(:meth:`voicereward.live.record.SessionRecord.append_event`)."""


@dataclass(frozen=True)
class FeedbackResult:
    """What became of one uploaded utterance."""

    step: int
    applied: bool
    feedback: Feedback
    audio: str
    message: str
    timing: dict[str, Any] = field(default_factory=dict)
    """When the speech began (``delay`` after the step's end, ``speech_stamp``) and, for a
    feedback learner, the ``credit`` of each step (:mod:`voicereward.live.teacher`)."""

    def to_dict(self) -> dict[str, Any]:
        return {
            "step": self.step,
            "applied": self.applied,
            "audio": self.audio,
            "message": self.message,
            **self.feedback.to_dict(),
            **self.timing,
        }


class StepWait:
    """One step at a time waiting for feedback, with pause, hold, skip, timeout and stop.

    :param log: appends an event (skip, timeout) to the log, returning it as stored
    :param wait_seconds: how long a step waits before it times out; 0: until resolved or
        skipped
    :param hold_seconds: how long one :meth:`hold` stops the clock at most
    :param paused: start paused
    """

    def __init__(
        self, log: Log, wait_seconds: float, hold_seconds: float, paused: bool = False
    ) -> None:
        self.lock = threading.Condition(threading.RLock())
        self.log = log
        self.wait_seconds = wait_seconds
        self.hold_seconds = hold_seconds
        self.paused = paused
        self.stopping = False
        self.item: Any = None
        """What waits (the owner's view of the step), None while no step waits."""
        self._step: int | None = None
        self._fields: dict[str, Any] = {}
        self._outcome: Any = None
        self._resolved = False
        self._wait_left = math.inf
        self._hold_until = 0.0
        self.log_error: str | None = None
        """Why the last timeout could not be logged (a full disk), None once it could."""

    # -- the page's side (any thread) -------------------------------------------------------

    def pause(self, paused: bool = True) -> None:
        """Pause (or resume): a waiting step's clock stops while paused."""
        with self.lock:
            self.paused = paused
            self.lock.notify_all()

    def stop(self) -> None:
        """Release a waiting step with no outcome; later waits end at once."""
        with self.lock:
            self.stopping = True
            self.lock.notify_all()

    def is_waiting(self, step: int) -> bool:
        """Whether ``step`` is the step waiting now (and not resolved yet)."""
        with self.lock:
            return self.item is not None and self._step == step

    def hold(self, step: int) -> bool:
        """The person started speaking about ``step``: stop its wait's clock for a while.
        False when it is not the waiting step."""
        with self.lock:
            if not self.is_waiting(step):
                return False
            self._hold_until = time.monotonic() + self.hold_seconds
            return True

    def release_hold(self) -> None:
        """Let the clock run again (the upload failed, or was not understood)."""
        with self.lock:
            self._hold_until = 0.0

    def skip(self, step: int) -> bool:
        """Go on without feedback for ``step`` (logged); False when it is not waiting."""
        with self.lock:
            if not self.is_waiting(step):
                return False
            self.resolve(self.log({"type": "skip", "step": step, **self._fields}))
            return True

    def judge(self, step: int, feedback: Feedback) -> tuple[bool, bool, str]:
        """What becomes of an utterance about ``step``, as the listener heard it.

        :return: whether the step is waiting; whether the feedback applies to it (waiting and
            understood: the caller logs it, then resolves the step with :meth:`resolve`,
            under :attr:`lock`); and what the page tells the person
        """
        with self.lock:
            waiting = self.is_waiting(step)
        if not waiting:
            message = f"step {step} is no longer waiting; the feedback was saved, not applied"
        elif feedback.reward is None:
            message = f"not understood ({feedback.reason}); say it again, or skip"
        else:
            message = f"applied to step {step}"
        return waiting, waiting and feedback.reward is not None, message

    def resolve(self, outcome: Any) -> None:
        """End the waiting step with ``outcome`` (what :meth:`wait` returns). The caller
        checks :meth:`is_waiting` under :attr:`lock` first, and logs what it must."""
        with self.lock:
            self._outcome, self._resolved = outcome, True
            self.item = None  # resolved once: later feedback or skip for it is not applied
            self.lock.notify_all()

    def seconds_left(self) -> float | None:
        """The waiting step's time left (rounded, for the page); None when unlimited or idle."""
        with self.lock:
            return None if math.isinf(self._wait_left) else round(self._wait_left, 1)

    # -- the trainer's side -----------------------------------------------------------------

    def until_resumed(self) -> None:
        """Block while paused (and not stopping)."""
        with self.lock:
            while self.paused and not self.stopping:
                self.lock.wait()

    def wait(
        self,
        step: int,
        item: Any,
        fields: dict[str, Any] | None = None,
        on_tick: Callable[[bool], None] | None = None,
    ) -> Any:
        """Make ``step`` the waiting step and block until it is resolved, skipped or timed out.

        :param step: the step's id (what the page names it by)
        :param item: what the owner shows of it while it waits (:attr:`item`)
        :param fields: added to the skip and timeout events (after ``type`` and ``step``)
        :param on_tick: called with :attr:`paused` under the lock whenever the wait wakes
        :return: what :meth:`resolve` was given, or the logged skip or timeout event; None
            when stopping
        """
        with self.lock:
            self.item, self._step, self._fields = item, step, dict(fields or {})
            self._outcome, self._resolved = None, False
            self._wait_left = self.wait_seconds or math.inf
            self._hold_until = 0.0
            last = time.monotonic()
            try:
                while not self._resolved:
                    if self.stopping:
                        return None
                    if on_tick is not None:
                        on_tick(self.paused)
                    now = time.monotonic()
                    if not self.paused and now >= self._hold_until:
                        self._wait_left -= now - last
                    last = now
                    if self._wait_left <= 0:
                        try:
                            event = self.log({"type": "timeout", "step": step, **self._fields})
                        except OSError as exc:  # a full disk: the step waits on, and retries
                            self.log_error = (
                                f"cannot log the timeout of step {step} ({exc.strerror or exc})"
                                f": trying again every {LOG_RETRY_SECONDS:g} s"
                            )
                            self._wait_left = LOG_RETRY_SECONDS
                            continue
                        self.log_error = None
                        self.resolve(event)
                        break
                    self.lock.wait(timeout=min(self._wait_left, 0.2))
                return self._outcome
            finally:
                self.item, self._wait_left = None, math.inf


class PageControls:
    """The page's pause, push-to-talk hold and skip buttons, for an owner that waits for
    feedback with a :class:`StepWait` in ``self._wait`` (the methods
    :mod:`voicereward.live.server` calls on a session)."""

    _wait: StepWait

    def pause(self, paused: bool = True) -> None:
        """Pause (or resume): a waiting step's clock stops, and no next step starts."""
        self._wait.pause(paused)

    def hold(self, step: int) -> bool:
        """The person started speaking about ``step``: stop its wait's clock for a while."""
        return self._wait.hold(step)

    def skip(self, step: int) -> bool:
        """Go on without feedback for ``step``; False when it is not the waiting step."""
        return self._wait.skip(step)
