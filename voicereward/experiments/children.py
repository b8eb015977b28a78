"""Child processes that end when their parent dies, even by ``kill -9``.

A killed parent runs no clean-up, so a process pool's workers (hundreds of MB each) and its
manager process would otherwise stay alive, idle, for as long as nobody kills them by hand.
:func:`die_with_parent` is their initializer: on Linux the kernel kills the child the moment
the parent goes (``prctl(PR_SET_PDEATHSIG)``); everywhere, a watchdog thread checks the
parent's pid once a second, which also covers a parent that died before the child got to ask.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time

PR_SET_PDEATHSIG = 1  # from <linux/prctl.h>

WATCH_SECONDS = 1.0
"""How often the watchdog checks that the parent is still there."""


def die_with_parent(parent_pid: int) -> None:
    """End this process when the process ``parent_pid`` (its parent) ends.

    :param parent_pid: ``os.getpid()`` of the parent, taken there: by the time this runs in
        the child the parent may already be gone (then the child ends at once)
    """
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):  # no usable libc: the watchdog alone
            pass
    watchdog = threading.Thread(
        target=_watch, args=(parent_pid,), name="die-with-parent", daemon=True
    )
    watchdog.start()


def _watch(parent_pid: int) -> None:
    # an orphan is re-parented (to init or a subreaper): its parent pid changes
    while os.getppid() == parent_pid:
        time.sleep(WATCH_SECONDS)
    os.kill(os.getpid(), signal.SIGKILL)
