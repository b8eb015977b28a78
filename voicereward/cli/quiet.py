"""How much a command prints besides its results: ``-q``/``-v`` of the root group, ``--json``,
and the progress bars.

- our own progress bars (``eval``, ``train``, ``experiment``) show when stderr is a terminal
  and ``-q`` is not given (:func:`progress`); our status notes ("loading the models...") go
  through :func:`note`, which ``-q`` silences;
- third-party progress bars (transformers' "Loading weights", Hugging Face downloads) show
  only with ``-v`` on a terminal, never in a ``--json`` run (:func:`json_run`);
- logging: ``-q`` errors only (transformers' too), default warnings, ``-v`` info, ``-vv``
  debug, with the logger's name.

What a command changes (logging levels, progress-bar switches, environment variables) is put
back when it ends, so a process that runs several commands (the tests, through click's
CliRunner) starts each one the same. Nothing here imports a model library: the switches of
one already imported are flipped, the others read their environment when they are imported.
"""

from __future__ import annotations

import logging
import os
import sys
from collections.abc import Callable

import click

QUIET, DEFAULT, VERBOSE, DEBUG = -1, 0, 1, 2
LEVELS = {QUIET: logging.ERROR, DEFAULT: logging.WARNING, VERBOSE: logging.INFO}

_state = {"verbosity": DEFAULT, "json": False, "third_party_off": False, "open": False}
_undo: list[Callable[[], None]] = []


def stderr_is_terminal() -> bool:
    """Whether stderr is a terminal (not a pipe, file or CliRunner's buffer)."""
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):  # closed or replaced by something without isatty
        return False


def configure(ctx: click.Context, verbosity: int) -> None:
    """Set this command's verbosity (:data:`QUIET` to :data:`DEBUG`); undone when ``ctx``
    closes."""
    _begin(ctx)
    _state["verbosity"] = verbosity
    root = logging.getLogger()
    if verbosity != DEFAULT:  # the default leaves logging as it is: warnings, bare
        saved_level = root.level
        root.setLevel(LEVELS.get(verbosity, logging.DEBUG))
        _undo.append(lambda: root.setLevel(saved_level))
    if verbosity >= VERBOSE:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
        root.addHandler(handler)
        _undo.append(lambda: root.removeHandler(handler))
    if verbosity <= QUIET:
        _set_env("TRANSFORMERS_VERBOSITY", "error")  # read when transformers is imported
        library = logging.getLogger("transformers")
        saved_library = library.level
        library.setLevel(logging.ERROR)
        _undo.append(lambda: library.setLevel(saved_library))
    if verbosity < VERBOSE or not stderr_is_terminal():
        _third_party_bars_off()


def json_run(ctx: click.Context) -> None:
    """A ``--json`` run: no third-party progress bar, whatever the verbosity."""
    _begin(ctx)
    _state["json"] = True
    _third_party_bars_off()


def is_quiet() -> bool:
    return _state["verbosity"] <= QUIET


def progress() -> bool:
    """Whether our own progress bars show: stderr is a terminal and ``-q`` was not given."""
    return not is_quiet() and stderr_is_terminal()


def note(message: str) -> None:
    """A status line on stderr ("loading the models..."), unless ``-q``."""
    if not is_quiet():
        click.echo(message, err=True)


def _begin(ctx: click.Context) -> None:
    """Start recording what this command changes, to undo when its outermost context closes."""
    if _state["open"]:
        return
    saved = dict(_state)
    _undo.append(lambda: _state.update(saved))
    _state["open"] = True
    ctx.find_root().call_on_close(_restore)


def _restore() -> None:
    while _undo:
        _undo.pop()()


def _set_env(name: str, value: str) -> None:
    saved = os.environ.get(name)
    os.environ[name] = value

    def undo() -> None:
        if saved is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = saved

    _undo.append(undo)


def _third_party_bars_off() -> None:
    """Turn off Hugging Face's and transformers' progress bars, for this process (imported or
    not yet) and the processes it starts; unless the user set HF_HUB_DISABLE_PROGRESS_BARS=0."""
    if _state["third_party_off"]:
        return
    _state["third_party_off"] = True
    try:  # light (no torch); imported before the variable is set, so that it stays switchable
        from huggingface_hub import constants
        from huggingface_hub import utils as hub
    except ImportError:  # pragma: no cover - a dependency of transformers
        _set_env("HF_HUB_DISABLE_PROGRESS_BARS", "1")
        return
    if constants.HF_HUB_DISABLE_PROGRESS_BARS is False:
        return
    hub_was_off = hub.are_progress_bars_disabled()
    transformers_was_on = _transformers_bars()
    if transformers_was_on is not None:
        sys.modules["transformers.utils.logging"].disable_progress_bar()
    hub.disable_progress_bars()
    _set_env("HF_HUB_DISABLE_PROGRESS_BARS", "1")  # for worker processes

    def undo() -> None:
        # transformers imported during the command read the hub's switch (off) then
        was_on = not hub_was_off if transformers_was_on is None else transformers_was_on
        if _transformers_bars() is not None and was_on:
            sys.modules["transformers.utils.logging"].enable_progress_bar()  # the hub's too
        if hub_was_off:
            hub.disable_progress_bars()
        else:
            hub.enable_progress_bars()

    _undo.append(undo)


def _transformers_bars() -> bool | None:
    """Whether transformers' progress bars are on; None when it is not imported."""
    module = sys.modules.get("transformers.utils.logging")
    return None if module is None else bool(module.is_progress_bar_enabled())
