"""StepWait, the live page's one waiting logic: pause, hold, skip, timeout, resolve, stop."""

from __future__ import annotations

import threading
import time
from typing import Any

from live_helpers import wait_for

from voicereward.live.waiting import StepWait
from voicereward.rl.feedback import record_of


class Waiter:
    """A StepWait with an in-memory log, and one step waiting in a background thread."""

    def __init__(self, wait_seconds: float = 0.0, hold_seconds: float = 5.0, **kwargs) -> None:
        self.events: list[dict[str, Any]] = []
        self.wait = StepWait(self.log, wait_seconds, hold_seconds, **kwargs)
        self.outcome: Any = "not returned"
        self.ticks: list[bool] = []
        self.thread: threading.Thread | None = None

    def log(self, event: dict[str, Any]) -> dict[str, Any]:
        stored = {"logged": True, **event}
        self.events.append(stored)
        return stored

    def start(self, step: int = 3) -> Waiter:
        def run() -> None:
            self.outcome = self.wait.wait(step, {"view": step}, {"episode": 1}, self.ticks.append)

        self.thread = threading.Thread(target=run, daemon=True)
        self.thread.start()
        wait_for(lambda: self.wait.is_waiting(step))
        return self

    def finish(self) -> Any:
        self.thread.join(10)
        assert not self.thread.is_alive()
        return self.outcome


def test_skip_ends_only_the_waiting_step_once_and_is_logged():
    waiter = Waiter().start(step=3)
    assert waiter.wait.item == {"view": 3}
    assert waiter.wait.seconds_left() is None  # wait_seconds 0: no timeout
    assert not waiter.wait.skip(4) and not waiter.wait.hold(4)
    assert waiter.wait.skip(3)
    assert waiter.finish() == {"logged": True, "type": "skip", "step": 3, "episode": 1}
    assert waiter.events == [waiter.outcome]
    assert waiter.wait.item is None and not waiter.wait.is_waiting(3)
    assert not waiter.wait.skip(3)  # resolved once
    assert waiter.ticks and not any(waiter.ticks)  # woke unpaused


def test_resolve_hands_its_outcome_to_the_waiting_thread_unlogged():
    waiter = Waiter().start()
    with waiter.wait.lock:
        assert waiter.wait.is_waiting(3)
        waiter.wait.resolve("understood")
    assert waiter.finish() == "understood"
    assert waiter.events == []


def test_the_step_times_out_after_wait_seconds():
    began = time.monotonic()
    waiter = Waiter(wait_seconds=0.2).start()
    assert 0 < waiter.wait.seconds_left() <= 0.2
    outcome = waiter.finish()
    assert time.monotonic() - began >= 0.2
    assert outcome == {"logged": True, "type": "timeout", "step": 3, "episode": 1}
    assert waiter.wait.seconds_left() is None


def test_pause_stops_the_clock_and_resume_restarts_it():
    waiter = Waiter(wait_seconds=0.2, paused=True).start()
    time.sleep(0.5)  # more than the wait: a running clock would have timed out
    assert waiter.wait.is_waiting(3) and waiter.wait.seconds_left() == 0.2
    assert waiter.ticks and all(waiter.ticks)  # woke paused
    waiter.wait.pause(False)
    assert waiter.finish()["type"] == "timeout"


def test_hold_stops_the_clock_until_it_is_released():
    waiter = Waiter(wait_seconds=0.2, hold_seconds=5.0).start()
    assert waiter.wait.hold(3)
    time.sleep(0.5)
    assert waiter.wait.is_waiting(3)
    waiter.wait.release_hold()
    assert waiter.finish()["type"] == "timeout"


def test_stop_releases_the_wait_and_ends_later_ones_at_once():
    waiter = Waiter().start()
    waiter.wait.stop()
    assert waiter.finish() is None
    assert waiter.wait.wait(4, {"view": 4}) is None and waiter.wait.item is None
    assert waiter.events == []  # nothing to log: the step stays unresolved


def test_until_resumed_blocks_while_paused():
    wait = StepWait(lambda event: event, 0.0, 5.0, paused=True)
    resumed = threading.Event()
    thread = threading.Thread(target=lambda: (wait.until_resumed(), resumed.set()), daemon=True)
    thread.start()
    assert not resumed.wait(0.2)
    wait.pause(False)
    assert resumed.wait(10)
    wait.pause(True)
    wait.stop()
    wait.until_resumed()  # stopping: returns although paused


def test_an_utterance_applies_only_when_understood_for_the_waiting_step():
    heard = record_of(1.0, "good", 0.9, "scripted", "scripted")
    unheard = record_of(None, "", None, "scripted", "scripted", reason="silence")
    waiter = Waiter().start(step=5)
    assert waiter.wait.judge(5, heard) == (True, True, "applied to step 5")
    assert waiter.wait.judge(5, unheard) == (
        True,
        False,
        "not understood (silence); say it again, or skip",
    )
    waiting, applied, message = waiter.wait.judge(4, heard)
    assert not waiting and not applied and message.startswith("step 4 is no longer waiting")
    waiter.wait.stop()
    waiter.finish()
