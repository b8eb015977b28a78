"""What the second-engine studies share (``second_engine_check.py``,
``second_opinion_check.py``): both run a second ASR engine beside the default one on the
calibration clips, during :func:`voicereward.reward.calibration_fit.fit`, and time it."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from voicereward.reward import calibration_fit


def output_folder(description: str, default: str, what: str) -> Path:
    """The study's ``--out`` folder (created), from the command line."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--out", default=default, help=what)
    out = Path(parser.parse_args().out)
    out.mkdir(parents=True, exist_ok=True)
    return out


def progress(line: str) -> None:
    """The fit's progress lines, on stderr (the figures go to stdout)."""
    print(line, file=sys.stderr)


class EngineTimer:
    """Times every call made through it; :meth:`summary` says the mean per clip."""

    def __init__(self, name: str) -> None:
        self.name, self.seconds, self.clips = name, 0.0, 0

    def __call__(self, transcribe: Callable[..., Any], *args: Any) -> Any:
        started = time.perf_counter()
        result = transcribe(*args)
        self.seconds += time.perf_counter() - started
        self.clips += 1
        return result

    def summary(self, decimals: int = 0) -> str:
        per_clip = self.seconds / max(self.clips, 1) * 1000
        return f"{self.name}: {per_clip:.{decimals}f} ms per clip over {self.clips} clips"


def after_each_split(visit: Callable[[Any, str, list, list, list[dict]], None]) -> None:
    """Make the calibration fit call ``visit(feedback, split, voices, clips, records)`` once
    a split's clips are recognised (the clips are still on disk), before it uses the records:
    the study adds its second engine's output to them there."""
    plain_run_split = calibration_fit.run_split

    def run_split(feedback, phrases, voices, scratch, split, rotate=False, progress=None):
        records = plain_run_split(feedback, phrases, voices, scratch, split, rotate, progress)
        clips = calibration_fit.split_clips(scratch, split, len(voices))
        visit(feedback, split, voices, clips, records)
        return records

    calibration_fit.run_split = run_split
