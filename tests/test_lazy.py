"""voicereward.lazy: one object per process, built once even when threads ask together."""

from __future__ import annotations

import threading
import time

import pytest

from voicereward.lazy import built_once


def test_the_factory_runs_once_however_many_threads_ask():
    calls = []

    def slow_factory():
        calls.append(1)
        time.sleep(0.05)  # long enough for every thread to be waiting on the lock
        return object()

    get = built_once(slow_factory)
    results = []
    threads = [threading.Thread(target=lambda: results.append(get())) for _ in range(8)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert len(calls) == 1 and len({id(r) for r in results}) == 1 and get() is results[0]


def test_a_failed_build_is_tried_again():
    attempts = []

    def flaky():
        attempts.append(1)
        if len(attempts) == 1:
            raise RuntimeError("not installed yet")
        return "engine"

    get = built_once(flaky)
    with pytest.raises(RuntimeError):
        get()
    assert get() == "engine" and get() == "engine" and len(attempts) == 2
