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

It measured the dataset-phrase gate's fit of that date; issue 28 replaced that fit (natural
speech, :mod:`voicereward.reward.natural_fit`), so the script runs only from a checkout of
before it (commit 52d8828 or earlier) and stops here with that message.
"""

from __future__ import annotations

from second_engine import EngineTimer, after_each_split, output_folder, progress  # beside

from voicereward.reward import calibration, calibration_fit
from voicereward.speech.asr.sphinx_engine import PocketSphinxEngine

EXTRA = "second_engine"


def main() -> None:
    # the rest is kept as the record of what was measured
    raise SystemExit(
        "second_engine_check.py measured the dataset-phrase gate's fit (2026-12-16); that fit "
        "was replaced in issue 28: run it from a checkout of commit 52d8828"
    )
    out = output_folder(__doc__.splitlines()[0], "/tmp/second-engine", "folder for the calibrators")
    sphinx = PocketSphinxEngine(vocabulary="dataset")
    timer = EngineTimer("PocketSphinx grammar")

    def add_agreement(feedback, split, voices, clips, records) -> None:
        for clip, record in zip(clips, records, strict=True):
            text = timer(sphinx.transcribe, str(clip.path)).text
            if record["signals"] is None:
                continue
            agree = 0.0
            if text and record["score"]:
                agree = 1.0 if feedback.sentiment.score(text) * record["score"] > 0 else -1.0
            record["signals"] = {**record["signals"], EXTRA: agree}

    after_each_split(add_agreement)
    for signals in (calibration.SIGNALS, calibration.SIGNALS + (EXTRA,)):
        # the fit and the Calibrator read these module names
        calibration_fit.SIGNALS = calibration.SIGNALS = signals
        meta = calibration_fit.fit(
            out / f"calibrator-{len(signals)}-signals.json",
            progress=progress,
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
    print(timer.summary(decimals=1))


if __name__ == "__main__":
    main()
