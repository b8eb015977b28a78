"""Does a second engine's agreement pay as a calibration signal? (issue 12, measured offline)

Fits the calibrator as ``voicereward calibrate`` does (same clips, splits, rule and transcript
cache), twice: with the seven committed signals, and with an eighth, ``second_engine``:
PocketSphinx with a JSGF grammar of the 100 dataset phrases hears every clip, and the signal
is +1 when the sentiment sign of its phrase agrees with Whisper's transcript's, -1 when it
disagrees, 0 when it heard nothing in the grammar. Prints every report group's coverage and
wrong-sign rate at the default and the strict threshold, and PocketSphinx's time per clip.
Writes the two calibrators under ``--out`` (never the committed one).

Run: ``python eval/second_engine_check.py [--out /tmp/second-engine]`` (about twice the time
of a cached ``voicereward calibrate``). Result of 2026-12-16:
``eval/results/calibration/README.md``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from voicereward.reward import calibration, calibration_fit
from voicereward.speech.asr.sphinx_engine import PocketSphinxEngine

EXTRA = "second_engine"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="/tmp/second-engine", help="folder for the calibrators")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    sphinx = PocketSphinxEngine(vocabulary="dataset")
    timing = {"seconds": 0.0, "clips": 0}
    plain_run_split = calibration_fit.run_split

    def run_split(feedback, phrases, voices, scratch, split, rotate=False, progress=None):
        records = plain_run_split(feedback, phrases, voices, scratch, split, rotate, progress)
        clips = calibration_fit.split_clips(scratch, split, len(voices))  # still on disk
        for clip, record in zip(clips, records, strict=True):
            started = time.perf_counter()
            text = sphinx.transcribe(str(clip.path)).text
            timing["seconds"] += time.perf_counter() - started
            timing["clips"] += 1
            if record["signals"] is None:
                continue
            agree = 0.0
            if text and record["score"]:
                agree = 1.0 if feedback.sentiment.score(text) * record["score"] > 0 else -1.0
            record["signals"] = {**record["signals"], EXTRA: agree}
        return records

    calibration_fit.run_split = run_split
    for signals in (calibration.SIGNALS, calibration.SIGNALS + (EXTRA,)):
        # the fit and the Calibrator read these module names
        calibration_fit.SIGNALS = calibration.SIGNALS = signals
        meta = calibration_fit.fit(
            out / f"calibrator-{len(signals)}-signals.json",
            progress=lambda line: print(line, file=sys.stderr),
        )
        print(f"{len(signals)} signals: ECE {meta['ece']}")
        for group, conditions in meta["by_condition"].items():
            for condition, figures in conditions.items():
                gated, strict = figures["gated"], figures["strict"]
                print(
                    f"  {group:<20} {condition:<6} default: coverage {gated['coverage']:.1%} "
                    f"wrong {gated['wrong_sign_rate']:.1%}; strict: coverage "
                    f"{strict['coverage']:.1%} wrong {strict['wrong_sign_rate']:.1%}"
                )
    per_clip = timing["seconds"] / max(timing["clips"], 1) * 1000
    print(f"PocketSphinx grammar: {per_clip:.1f} ms per clip over {timing['clips']} clips")


if __name__ == "__main__":
    main()
