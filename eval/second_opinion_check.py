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

from collections import defaultdict

from second_engine import EngineTimer, after_each_split, output_folder, progress  # beside

from voicereward.reward import calibration, calibration_fit
from voicereward.speech.asr import load_engine
from voicereward.speech.audio import SAMPLE_RATE, load_audio
from voicereward.text import normalize

HELD_OUT_FAMILY = ("piper:joe",)


def main() -> None:
    out = output_folder(__doc__.splitlines()[0], "/tmp/second-opinion", "folder for outputs")
    base = calibration_fit.CachedTranscriber(
        load_engine("whisper", model="base", window_seconds=20.0), out / "base-transcripts.json"
    )
    timer = EngineTimer("Whisper base")
    records: list[dict] = []

    def hear(path: str):  # timed with the file's decoding, as the README's figures were
        return base.transcribe(load_audio(path), SAMPLE_RATE)

    def add_second_opinion(feedback, split, voices, clips, split_records) -> None:
        wanted = split == "test" or tuple(voices) == (calibration_fit.SEEN_NEURAL_VOICE,)
        for clip, record in zip(clips, split_records, strict=True):
            record["second_text"] = record["second_score"] = None
            if split == "fit" or not wanted or not record["heard"]:
                continue
            text = timer(hear, str(clip.path)).text
            record["second_text"] = text
            record["second_score"] = feedback.sentiment.score(text) if text.strip() else 0.0
        base.save()
        records.extend(split_records)

    after_each_split(add_second_opinion)
    calibration_fit.fit(out / "calibrator.json", progress=progress)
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
    print(timer.summary())


if __name__ == "__main__":
    main()
