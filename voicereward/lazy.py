"""One object per process, built on first use.

The speech side's engines (espeak-ng's library, the VAD's ONNX session, DeepFilterNet) are
costly to build and safe to share between threads; two threads asking for one at the same
moment must not build two.
"""

from __future__ import annotations

import functools
import threading
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")


def built_once(factory: Callable[[], T]) -> Callable[[], T]:
    """``factory()`` on the first call, under a lock, and its result on every later call.

    A factory that raises builds nothing: the next call tries again (e.g. after the missing
    package was installed).
    """
    lock = threading.Lock()
    built: list[T] = []

    @functools.wraps(factory)
    def get() -> T:
        with lock:
            if not built:
                built.append(factory())
            return built[0]

    return get
