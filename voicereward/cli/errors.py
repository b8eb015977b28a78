"""The CLI's error boundary: every error a command meets becomes one ``error: ...`` line on
stderr and an exit status that says whose it was (:func:`friendly_errors`): the input's
(:data:`EXIT_BAD_INPUT`) or the machine's (:data:`EXIT_ENVIRONMENT`: a full disk, an
unwritable folder, memory). No traceback reaches the user for either.

:mod:`voicereward.cli.options` re-exports these for the commands.
"""

from __future__ import annotations

import errno
import functools
import sqlite3
import sys

import click

from voicereward.errors import UserError

EXIT_BAD_INPUT = 2
"""Exit status of a command given wrong input: a bad option or file (:class:`UserError`)."""

EXIT_ENVIRONMENT = 1
"""Exit status of a command the machine stopped: a full disk, a folder it may not write, a
database that cannot be written, memory (:func:`environment_error`)."""

_FULL_DISK = (errno.ENOSPC, errno.EDQUOT)


def environment_error(exc: BaseException) -> str | None:
    """The one-line message of an error the environment caused (an ``OSError``, SQLite's,
    libsndfile's or safetensors' failing writes, memory), or None for any other error.

    The libraries are looked up where already imported, so the CLI imports none of them."""
    if isinstance(exc, MemoryError):
        return "out of memory: give smaller counts (--runs, --episodes, images) or free memory"
    text = " ".join(str(exc).split())  # one line
    if isinstance(exc, OSError):
        if exc.strerror and exc.filename is not None:
            text = f"{exc.filename}: {exc.strerror}"
        elif exc.strerror:
            text = exc.strerror
        full = exc.errno in _FULL_DISK
    elif isinstance(exc, (sqlite3.OperationalError, sqlite3.DatabaseError)):
        full = "full" in text.lower()
        text = f"database error: {text}"
    elif _is_library_error(exc, "soundfile", "LibsndfileError") or _is_library_error(
        exc, "safetensors", "SafetensorError"
    ):
        full = "space" in text.lower() or "full" in text.lower()
        text = f"cannot write a file: {text}"
    else:
        return None
    if (full or "no space left" in text.lower()) and "free some" not in text:
        text += " (the disk is full: free some space and run again; what was complete is kept)"
    return text or type(exc).__name__


def _is_library_error(exc: BaseException, module: str, name: str) -> bool:
    library = sys.modules.get(module)
    error = getattr(library, name, None) if library is not None else None
    return isinstance(error, type) and isinstance(exc, error)


def friendly_errors(func):
    """The CLI's error boundary around a command, each error as one ``error: ...`` line on
    stderr: a :class:`UserError` exits :data:`EXIT_BAD_INPUT` (2); an error of the
    environment (:func:`environment_error`: a full disk, an unwritable folder, a failing
    database write, memory) exits :data:`EXIT_ENVIRONMENT` (1). Files already complete stay
    (every file is written atomically; the run store keeps each finished run)."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        try:
            return func(*args, **kwargs)
        except UserError as exc:
            click.echo(f"error: {_one_line(exc)}", err=True)
            sys.exit(EXIT_BAD_INPUT)
        except Exception as exc:
            message = environment_error(exc)
            if message is None:
                raise
            click.echo(f"error: {message}", err=True)
            sys.exit(EXIT_ENVIRONMENT)
        except MemoryError as exc:
            click.echo(f"error: {environment_error(exc)}", err=True)
            sys.exit(EXIT_ENVIRONMENT)

    return wrapper


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__
