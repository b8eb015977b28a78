"""The checked types of the CLI's option values: a value that would break a command later
is refused while its options are parsed (exit 2, one line), before any model loads.

- :func:`finite_float`, the type of every float option: no NaN, no infinity (click's FLOAT
  and FloatRange take them);
- :func:`count`, the type of every count: an upper bound, so that a typo costs an error, not
  the machine's memory;
- :class:`OutputFolder` and :class:`OutputFile`: an output path that cannot be written;
- :data:`SEED`: a seed numpy, torch and the environment accept.

:mod:`voicereward.cli.options` builds the options on them (and re-exports them).
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

import click


def _finite(number: float, given, param, ctx, fail) -> float:
    if not math.isfinite(number):
        fail(f"{given} is not a finite number", param, ctx)
    return number


class FiniteFloat(click.types.FloatParamType):
    """A float option that refuses NaN and the infinities (``nan``, ``inf``, ``1e309``):
    click's FLOAT takes them."""

    def convert(self, value, param, ctx) -> float:
        return _finite(super().convert(value, param, ctx), value, param, ctx, self.fail)


class FiniteFloatRange(click.FloatRange):
    """click's FloatRange, refusing NaN (which compares false with both bounds, so the range
    lets it through) and the infinities."""

    def convert(self, value, param, ctx) -> float:
        number = click.types.FloatParamType.convert(self, value, param, ctx)
        return super().convert(_finite(number, value, param, ctx, self.fail), param, ctx)


FINITE_FLOAT = FiniteFloat()


def finite_float(
    low: float | None = None,
    high: float | None = None,
    *,
    min_open: bool = False,
    max_open: bool = False,
) -> click.ParamType:
    """The type of every float option: finite, and within the bounds given (shown in the
    help as click's FloatRange shows them)."""
    if low is None and high is None:
        return FINITE_FLOAT
    return FiniteFloatRange(low, high, min_open=min_open, max_open=max_open)


class Count(click.types.IntParamType):
    """An integer from ``low`` to ``high``: every count (runs, episodes, images...) has an
    upper bound, so that a typo costs an error, not the machine's memory. The bound is not
    printed in the help; an out-of-range value's error says it."""

    def __init__(self, low: int, high: int):
        self.low, self.high = low, high

    def convert(self, value, param, ctx) -> int:
        number = super().convert(value, param, ctx)
        if not self.low <= number <= self.high:
            self.fail(f"{number} is out of range: give {self.low} to {self.high:,}", param, ctx)
        return number


MAX_RUNS = 10_000
"""Most ``--runs`` (seeds per setting; the paper's grid has 30)."""
MAX_EPISODES = 10_000_000
"""Most ``--episodes`` of one run (the paper's: 20,000)."""
MAX_IMAGES = 10_000
"""Most rendered images per state (``--train-images``, ``--per-class``...)."""
MAX_WAIT_SECONDS = 86_400.0
"""Most seconds a live step waits for feedback (a day)."""


def count(low: int = 0, high: int = MAX_RUNS) -> Count:
    """The type of a count option: an integer in [``low``, ``high``]."""
    return Count(low, high)


def _nearest_existing(path: Path) -> Path:
    """``path``, or its nearest ancestor that exists (as seen by ``lstat``)."""
    path = Path(os.path.abspath(path))
    while not os.path.lexists(path) and path.parent != path:
        path = path.parent
    return path


def output_folder_problem(path: str | os.PathLike) -> str | None:
    """Why ``path`` cannot be an output folder (not a folder, cannot be created there, not
    writable), or None when it can: the folder, or the nearest existing one above it, gets
    a probe folder made and removed. Nothing else is created."""
    try:
        existing = _nearest_existing(Path(path))
    except ValueError as exc:  # an embedded NUL
        return f"not a usable path ({exc})"
    if not existing.is_dir():
        return f"{existing} is not a folder" if existing.exists() else f"{existing}: not found"
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".voicereward-probe-", dir=existing))
    except OSError as exc:
        what = "write in" if existing == Path(os.path.abspath(path)) else "create a folder in"
        return f"cannot {what} {existing}: {exc.strerror or exc}"
    return None


class OutputFolder(click.Path):
    """A folder the command writes into: refused while parsing (exit 2, one line) when it is
    a file, or cannot be created or written, so that the command stops before it loads a
    model or trains (``--out /proc/nope``)."""

    def __init__(self):
        super().__init__(file_okay=False)

    def convert(self, value, param, ctx):
        path = super().convert(value, param, ctx)
        problem = output_folder_problem(path)
        if problem is not None:
            self.fail(problem, param, ctx)
        return path


class OutputFile(click.Path):
    """A file the command writes: its folder must be one :class:`OutputFolder` accepts."""

    def __init__(self):
        super().__init__(dir_okay=False)

    def convert(self, value, param, ctx):
        path = super().convert(value, param, ctx)
        problem = output_folder_problem(Path(os.path.abspath(path)).parent)
        if problem is not None:
            self.fail(problem, param, ctx)
        return path


class SeedType(click.ParamType):
    """A seed: an integer in [0, 2**32), the range numpy, torch and the environment accept.
    Checked while parsing, so a bad seed stops a command before it writes anything."""

    name = "seed"

    def convert(self, value, param, ctx) -> int:
        try:
            seed = int(value)
        except (TypeError, ValueError):
            self.fail(f"{value!r} is not an integer: give a seed from 0 to 4294967295", param, ctx)
        if not 0 <= seed < 2**32:
            self.fail(f"{value} is out of range: a seed is from 0 to 4294967295", param, ctx)
        return seed


SEED = SeedType()
