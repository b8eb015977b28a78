"""Does a second engine pay as a second opinion on the clips the gate abstains on? (issue 12)

The gate abstains on clips whose calibrated confidence is below ``min_confidence``. This asks
whether a slower, larger engine, run only on those clips (so the median latency would not
change), could give some of them back: a clip below the threshold but at or above a lower
*floor* is answered when Whisper ``base``'s transcript has the same sentiment sign as tiny.en's.
The floor is chosen by the calibrator's own rule (the lowest floor at which every condition of
the hibari validation clips meets its wrong-sign limit); the held-out family (piper:joe) is
then reported, with the floor at 0 too (every agreeing clip given back) to show the most the
idea can buy.

Fits the calibrator as ``voicereward calibrate`` does (same clips, splits, rule and transcript
cache) and writes it under ``--out`` (never the committed one); base hears the hibari
validation clips and every test clip (its transcripts are cached in ``--out``). Prints, per
report group and condition: the gate's coverage / wrong-sign rate, the same with the second
opinion at the chosen floor and at floor 0, and how many of the clips below the gate were right
or wrong, and of those how many base agreed with (same sign; same text). Base's time per clip.

Run: ``python eval/second_opinion_check.py [--out /tmp/second-opinion]`` (about 25 min on 2
cores, most of it base). Result of 2026-12-17: ``eval/results/calibration/README.md``.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import defaultdict
from pathlib import Path

from voicereward.reward import calibration, calibration_fit
from voicereward.speech.asr import load_engine
from voicereward.speech.audio import SAMPLE_RATE, load_audio
from voicereward.text import normalize

HELD_OUT_FAMILY = ("piper:joe",)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="/tmp/second-opinion", help="folder for outputs")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    base = calibration_fit.CachedTranscriber(
        load_engine("whisper", model="base", window_seconds=20.0), out / "base-transcripts.json"
    )
    timing = {"seconds": 0.0, "clips": 0}
    records: list[dict] = []
    plain_run_split = calibration_fit.run_split

    def run_split(feedback, phrases, voices, scratch, split, rotate=False, progress=None):
        split_records = plain_run_split(feedback, phrases, voices, scratch, split, rotate, progress)
        clips = calibration_fit.split_clips(scratch, split, len(voices))  # still on disk
        wanted = split == "test" or tuple(voices) == (calibration_fit.SEEN_NEURAL_VOICE,)
        for clip, record in zip(clips, split_records, strict=True):
            record["second_text"] = record["second_score"] = None
            if split == "fit" or not wanted or not record["heard"]:
                continue
            started = time.perf_counter()
            text = base.transcribe(load_audio(str(clip.path)), SAMPLE_RATE).text
            timing["seconds"] += time.perf_counter() - started
            timing["clips"] += 1
            record["second_text"] = text
            record["second_score"] = feedback.sentiment.score(text) if text.strip() else 0.0
        base.save()
        records.extend(split_records)
        return split_records

    calibration_fit.run_split = run_split
    calibration_fit.fit(out / "calibrator.json", progress=lambda line: print(line, file=sys.stderr))
    model = calibration.Calibrator.load(out / "calibrator.json")
    threshold = model.min_confidence
    for r in records:
        r["p"] = model.probability(r["signals"]) if r["heard"] else None

    def agrees(r: dict) -> bool:
        return r["second_score"] is not None and r["second_score"] * r["score"] > 0

    def second_confidence(r: dict) -> float | None:
        # a clip below the gate is given back at a floor only if base agrees: as a confidence
        # that the calibrator's own threshold rule and gate figures can read (-1: never)
        if r["p"] is None or r["score"] is None or r["p"] >= threshold or agrees(r):
            return r["p"]
        return -1.0

    def figures(rs: list[dict], confidences: list, at: float) -> tuple[float, float]:
        gate = calibration_fit.gate_figures(rs, confidences, at)
        return gate["coverage"], gate["wrong_sign_rate"]

    def by_condition(rs: list[dict]) -> dict[str, list[dict]]:
        grouped = defaultdict(list)
        for r in rs:
            grouped[r["condition"]].append(r)
        return dict(sorted(grouped.items()))

    groups = calibration_fit.report_groups(records, HELD_OUT_FAMILY)
    validation = groups[calibration_fit.THRESHOLD_GROUP]
    floor = min(
        calibration_fit.choose_threshold(validation, [second_confidence(r) for r in validation]),
        threshold,
    )
    print(f"min_confidence {threshold:.2f}; second-opinion floor (hibari validation) {floor:.2f}")
    for name, rs in groups.items():
        if name == "validation_espeak" or not rs:
            continue  # base did not hear them
        for condition, sub in by_condition(rs).items():
            plain = [r["p"] for r in sub]
            second = [second_confidence(r) for r in sub]
            gate = figures(sub, plain, threshold)
            chosen, every = figures(sub, second, floor), figures(sub, second, 0.0)
            below = [r for r in sub if r["p"] is not None and r["p"] < threshold]
            same_sign = [r for r in below if r["score"] is not None and agrees(r)]
            same_text = [
                r
                for r in below
                if r["second_text"] is not None
                and normalize(r["second_text"]) == normalize(r["transcript"])
            ]
            print(
                f"  {name:<20} {condition:<6} gate {gate[0]:.1%} / {gate[1]:.1%}; at the floor "
                f"{chosen[0]:.1%} / {chosen[1]:.1%}; floor 0 {every[0]:.1%} / {every[1]:.1%}; "
                f"below the gate {len(below)} (right {sum(r['right'] for r in below)}, wrong "
                f"{sum(r['wrong'] for r in below)}), base same sign {len(same_sign)} (wrong "
                f"{sum(r['wrong'] for r in same_sign)}), same text {len(same_text)} (wrong "
                f"{sum(r['wrong'] for r in same_text)})"
            )
    per_clip = timing["seconds"] / max(timing["clips"], 1) * 1000
    print(f"Whisper base: {per_clip:.0f} ms per clip over {timing['clips']} clips")


if __name__ == "__main__":
    main()
