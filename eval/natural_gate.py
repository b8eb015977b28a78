"""ASR settings and the calibrated gate on natural trainer speech (issue 28).

Speaks the natural corpus's ``fit`` and ``validation`` splits with their voices (clean and
10 dB, :mod:`voicereward.reward.natural_fit`), the dataset's calibration clips
(:func:`voicereward.reward.calibration_fit.dataset_plan`) and the dataset as ``voicereward
eval`` speaks it (its default voices but ``piper:joe``, an evaluation voice of the corpus),
and transcribes them once per ASR setting into the shared transcript cache (2 worker
processes). Then:

- ``transcribe``: fill the cache (default settings first; writes
  ``eval/results/natural/asr_confusions_fit.csv`` as soon as the default fit transcripts
  exist), then the candidate settings on validation and on the dataset's espeak-ng clips;
- ``settings``: the settings table on validation (exact transcripts, sign accuracy of the
  transcript, median ms per clip) and the dataset's clean exact rate;
- ``timing``: the Whisper time per clip of every setting on the same validation clips, in
  one process and interleaved (a rotating order per clip), so that the machine's load falls
  on all settings alike; median ms and the ratio to the default, with the load average,
  added to ``asr_settings.json`` as ``interleaved_timing``;
- ``gate``: fit the candidate signal sets, choose by the corpus rule, report; with
  ``--write`` also writes ``voicereward/data/calibrator.json`` (as ``voicereward calibrate``
  does). Cached transcripts only: a few minutes, so rerun it after a new sentiment model.

Never reads ``corpora/natural/evaluation.csv`` or its voices.

    nice -n 10 .venv/bin/python eval/natural_gate.py transcribe
    nice -n 10 .venv/bin/python eval/natural_gate.py settings
    nice -n 10 .venv/bin/python eval/natural_gate.py timing --clips 40
    nice -n 10 .venv/bin/python eval/natural_gate.py gate --write
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import sys
import time
from pathlib import Path

from voicereward.reward import calibration_fit, natural_fit
from voicereward.reward.calibration import CALIBRATOR_PATH, PHRASES_SIGNALS

RESULTS = Path(__file__).resolve().parent / "results" / "natural"
CLIPS = natural_fit.clip_folder()
DATASET_VOICES = ("en-us", "en-gb", "en-us+f3", "hibari:heart")
"""``voicereward eval``'s default voices without ``piper:joe`` (an evaluation voice)."""
ESPEAK_DATASET_VOICES = ("en-us", "en-gb", "en-us+f3")

SETTINGS: dict[str, dict] = {
    "default": {},
    "beam10": {"beam_size": 10},
    "no_preference": {"prefer_vocabulary": None},
    "pad0.5": {"pad_seconds": 0.5},
    "prompt": {"hint": "sentences"},
    "beam5": {"beam_size": 5},
    "tokens12": {"tokens_per_second": 12.0},
}
"""Candidate Whisper settings (changes from the engine's defaults)."""


def say(line: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {line}", file=sys.stderr, flush=True)


def transcriber(setting: str):
    from voicereward.speech.asr import load_engine

    engine = load_engine("whisper", **SETTINGS[setting])
    return natural_fit.CachedTranscriber(engine, natural_fit.transcript_cache(engine))


def natural_clips(split: str) -> list[natural_fit.NaturalClip]:
    return natural_fit.gate_clips(split, CLIPS / "natural")


def dataset_eval_clips(voices=natural_fit.DATASET_VOICES) -> list:
    clips = natural_fit.dataset_eval_clips(CLIPS / "dataset_eval")
    return [c for c in clips if c.voice in voices]


def cached(cache, path) -> dict:
    from voicereward.speech.audio import load_audio

    return cache.known(natural_fit.clip_key(load_audio(path)))


def write_confusions(cache, clips) -> Path:
    """The fit split's transcripts: text, transcript, sign, voice, condition."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    out = RESULTS / "asr_confusions_fit.csv"
    with open(out, "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(["text", "transcript", "sign", "voice", "condition"])
        for clip in clips:
            writer.writerow(
                [clip.text, cached(cache, clip.path)["text"], clip.sign, clip.voice, clip.condition]
            )
    return out


def transcribe(settings: list[str], workers: int) -> None:
    default = transcriber("default")
    validation = natural_clips("validation")
    say(f"natural validation: {len(validation)} clips")
    natural_fit.prefetch([c.path for c in validation], default, {}, workers, say)
    fit = natural_clips("fit")
    say(f"natural fit: {len(fit)} clips")
    natural_fit.prefetch([c.path for c in fit], default, {}, workers, say)
    say(f"wrote {write_confusions(default, fit)}")
    dataset = dataset_eval_clips()
    say(f"dataset eval clips: {len(dataset)}")
    natural_fit.prefetch([c.path for c in dataset], default, {}, workers, say)
    espeak_clean = [c for c in dataset_eval_clips(ESPEAK_DATASET_VOICES) if c.condition == "clean"]
    # interleaved voice by voice, so that a stopped run leaves every voice represented
    per_voice = [
        [c for c in validation if c.voice == v] for v in dict.fromkeys(c.voice for c in validation)
    ]
    validation = [c for group in zip(*per_voice, strict=True) for c in group]
    for setting in settings:
        if setting == "default":
            continue
        cache = transcriber(setting)
        say(f"setting {setting}: validation")
        natural_fit.prefetch([c.path for c in validation], cache, SETTINGS[setting], workers, say)
        say(f"setting {setting}: dataset espeak-ng clean")
        natural_fit.prefetch([c.path for c in espeak_clean], cache, SETTINGS[setting], workers, say)
    say("done")


def feedback_for(setting: str):
    """The ungated pipeline over the cached transcripts of ``setting`` (default student)."""
    from voicereward.reward.pipeline import VoiceFeedback

    return VoiceFeedback(transcriber(setting), None, min_confidence=None, calibrator=None)


def setting_rows(settings: list[str], gate) -> list[dict]:
    """Per setting: validation exact rate, transcript sign accuracy and median ms per clip
    (clean / 10 dB), the gate's figures at its threshold, the dataset's clean exact rate;
    on the clips every setting has transcribed (a stopped run: fewer, the same for all)."""
    validation = natural_clips("validation")
    espeak_clean = [c for c in dataset_eval_clips(ESPEAK_DATASET_VOICES) if c.condition == "clean"]
    caches = {setting: transcriber(setting) for setting in settings}
    validation = [c for c in validation if all(cached(k, c.path) for k in caches.values())]
    espeak_clean = [c for c in espeak_clean if all(cached(k, c.path) for k in caches.values())]
    say(f"settings on {len(validation)} validation clips, {len(espeak_clean)} dataset clips")
    rows = []
    for setting in settings:
        cache = caches[setting]
        feedback = feedback_for(setting)
        records = calibration_fit.run_clips(feedback, validation, "validation")
        dataset = calibration_fit.run_clips(feedback, espeak_clean, "dataset")
        row = {"setting": setting, "options": SETTINGS[setting], "clips": len(validation)}
        if gate is not None and gate.uses("phrase_distance"):
            natural_fit.add_phrase_distances(records)
        for condition in ("clean", "snr10"):
            rs = [r for r in records if r["condition"] == condition]
            verdicts = [r for r in rs if r["label"] != 0]
            ms = [
                cached(cache, c.path)["seconds"] * 1000
                for c in validation
                if c.condition == condition
            ]
            row[condition] = {
                "n": len(rs),
                "exact": natural_fit.exact_rate(rs),
                "sign_accuracy": sum(r["right"] for r in verdicts) / max(len(verdicts), 1),
                "median_ms": statistics.median(ms) if ms else float("nan"),
            }
            if gate is not None:

                def confidence(r):
                    return gate.probability(r["signals"]) if r["heard"] else None

                row[condition]["gate"] = natural_fit.figures(
                    verdicts, confidence, gate.min_confidence
                )
        row["dataset_exact_clean_espeak"] = natural_fit.exact_rate(dataset)
        rows.append(row)
    return rows


def print_settings(rows: list[dict]) -> None:
    print(
        "| setting | exact clean / 10 dB | sign acc. clean / 10 dB | median ms clean / 10 dB "
        "| gate coverage clean / 10 dB | gate wrong clean / 10 dB | dataset exact clean |"
    )
    print("|---|---|---|---|---|---|---|")
    for row in rows:
        c, n = row["clean"], row["snr10"]
        gate = ""
        if "gate" in c:
            gate = (
                f"{c['gate']['coverage']:.1%} / {n['gate']['coverage']:.1%} | "
                f"{c['gate']['wrong_sign_rate']:.1%} / {n['gate']['wrong_sign_rate']:.1%}"
            )
        else:
            gate = "- | -"
        print(
            f"| {row['setting']} | {c['exact']:.1%} / {n['exact']:.1%} | "
            f"{c['sign_accuracy']:.1%} / {n['sign_accuracy']:.1%} | "
            f"{c['median_ms']:.0f} / {n['median_ms']:.0f} | {gate} | "
            f"{row['dataset_exact_clean_espeak']:.1%} |"
        )


TIMING_SETTINGS = ("default", "beam10", "beam5", "no_preference", "pad0.5", "prompt", "tokens12")


def timing(settings: list[str], clips: int) -> dict:
    """Whisper time per clip of every setting on the same validation clips, interleaved.

    One engine per setting (``cpu_threads=1``, in this process), ``clips`` validation clips
    taken evenly (every k-th); each clip is transcribed by every setting in a rotating order
    (clip i starts at setting i mod n), so that the machine's load falls on all alike. One
    untimed warm-up clip per engine first. Reports the median ms per setting, its ratio to
    the default's median and the median of the per-clip ratios, with the load average before
    and after. Nothing is cached."""
    import os

    from voicereward.speech.asr import load_engine
    from voicereward.speech.audio import SAMPLE_RATE, load_audio

    if "default" not in settings:
        settings = ["default", *settings]
    validation = natural_clips("validation")
    step = max(len(validation) // clips, 1)
    chosen = validation[::step][:clips]
    audio = [load_audio(c.path) for c in chosen]
    engines = {s: load_engine("whisper", cpu_threads=1, **SETTINGS[s]) for s in settings}
    for engine in engines.values():
        engine.transcribe(audio[0], SAMPLE_RATE)
    load_before = os.getloadavg()
    say(
        f"timing {len(settings)} settings on {len(chosen)} clips (every {step}th); "
        f"load {load_before[0]:.2f} {load_before[1]:.2f} {load_before[2]:.2f}"
    )
    ms: dict[str, list[float]] = {s: [] for s in settings}
    started = time.perf_counter()
    for i, samples in enumerate(audio):
        order = settings[i % len(settings) :] + settings[: i % len(settings)]
        for s in order:
            t0 = time.perf_counter()
            engines[s].transcribe(samples, SAMPLE_RATE)
            ms[s].append((time.perf_counter() - t0) * 1000)
        if (i + 1) % 10 == 0:
            say(f"{i + 1}/{len(audio)} clips")
    load_after = os.getloadavg()
    base = statistics.median(ms["default"])
    rows = []
    for s in settings:
        rows.append(
            {
                "setting": s,
                "options": SETTINGS[s],
                "median_ms": statistics.median(ms[s]),
                "mean_ms": statistics.fmean(ms[s]),
                "ratio_of_medians": statistics.median(ms[s]) / base,
                "median_clip_ratio": statistics.median(
                    a / b for a, b in zip(ms[s], ms["default"], strict=True)
                ),
            }
        )
    result = {
        "clips": len(chosen),
        "every": step,
        "conditions": {k: sum(c.condition == k for c in chosen) for k in ("clean", "snr10")},
        "cpu_threads": 1,
        "load_before": list(load_before),
        "load_after": list(load_after),
        "wall_s": time.perf_counter() - started,
        "rows": rows,
        "ms": ms,
    }
    print(
        f"load average (1/5/15 min) before {load_before[0]:.2f} / {load_before[1]:.2f} / "
        f"{load_before[2]:.2f}, after {load_after[0]:.2f} / {load_after[1]:.2f} / "
        f"{load_after[2]:.2f}; {len(chosen)} clips, {result['wall_s']:.0f} s"
    )
    print("| setting | median ms | ratio to default (medians) | median per-clip ratio |")
    print("|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['setting']} | {r['median_ms']:.0f} | {r['ratio_of_medians']:.2f} | "
            f"{r['median_clip_ratio']:.2f} |"
        )
    return result


def merge_timing(path: Path, result: dict) -> None:
    """Add the interleaved timing to the settings table's JSON (``interleaved_timing`` of
    each row it timed, with the run's clips and load average)."""
    if not path.is_file():
        say(f"no {path}: run `settings` first; timing not written")
        return
    rows = json.loads(path.read_text())
    run = {k: v for k, v in result.items() if k not in ("rows", "ms")}
    timed = {r["setting"]: r for r in result["rows"]}
    for row in rows:
        if row["setting"] in timed:
            t = timed[row["setting"]]
            row["interleaved_timing"] = {
                **{k: t[k] for k in ("median_ms", "mean_ms", "ratio_of_medians")},
                "median_clip_ratio": t["median_clip_ratio"],
                "ms": result["ms"][row["setting"]],
                "run": run,
            }
    path.write_text(json.dumps(rows, indent=1) + "\n")
    say(f"timing added to {path}")


def keep_timing(path: Path, rows: list[dict]) -> None:
    """Carry an earlier ``interleaved_timing`` of each setting over to the new rows."""
    if not path.is_file():
        return
    old = {r["setting"]: r for r in json.loads(path.read_text())}
    for row in rows:
        if "interleaved_timing" in old.get(row["setting"], {}):
            row["interleaved_timing"] = old[row["setting"]]["interleaved_timing"]


BASE = ("avg_logprob", "no_speech_prob", "nbest_agreement", "magnitude", "snr_db")
SIGNAL_SETS: dict[str, tuple[str, ...]] = {
    "base+wps": (*BASE, "words_per_second"),
    "base": BASE,
    "base+wps+log_seconds": (*BASE, "words_per_second", "log_seconds"),
    "base+wps+phrase_distance": (*BASE, "words_per_second", "phrase_distance"),
    "base+log_seconds": (*BASE, "log_seconds"),
    "old7": PHRASES_SIGNALS,
}
"""The candidate signal sets of the gate (``base``: the ASR, sentiment and noise signals)."""


def gate_records() -> dict[str, list[dict]]:
    """Records of every clip set of the gate's fit (cached transcripts, current student)."""
    feedback = feedback_for("default")
    sets = calibration_fit.gate_clip_sets(CLIPS)
    every = [c.path for members in sets.values() for c in members]
    natural_fit.prefetch(every, feedback.asr, {}, 2, say)
    records = {
        name: calibration_fit.run_clips(feedback, members, name) for name, members in sets.items()
    }
    natural_fit.add_phrase_distances([r for rs in records.values() for r in rs])
    return records


def gate_row(name, model, threshold, records) -> dict:
    validation, dataset = records["natural_validation"], records["dataset"]

    def confidence(r):
        return model.probability(r["signals"]) if r["heard"] else None

    summary = natural_fit.summary(validation, dataset, confidence, threshold)
    by = summary["validation"]["by_condition"]
    return {
        "candidate": name,
        "signals": list(model.signals),
        "threshold": threshold,
        "clean_coverage": by["clean"]["gated"]["coverage"],
        "clean_wrong": by["clean"]["gated"]["wrong_sign_rate"],
        "snr10_coverage": by["snr10"]["gated"]["coverage"],
        "snr10_wrong": by["snr10"]["gated"]["wrong_sign_rate"],
        "dataset_coverage": summary["dataset"]["all"]["gated"]["coverage"],
        "dataset_wrong": summary["dataset"]["all"]["gated"]["wrong_sign_rate"],
        "dataset_clean_coverage": summary["dataset"]["by_condition"]["clean"]["gated"]["coverage"],
        "ece": summary["validation"]["ece"],
        "summary": summary,
    }


def gate(write: bool, before: str) -> dict:
    from voicereward.reward.calibration import Calibrator

    records = gate_records()
    sentiment = feedback_for("default").sentiment.name
    rows = []
    committed = Calibrator.load(before)
    rows.append(
        gate_row("before (its own threshold)", committed, committed.min_confidence, records)
    )
    for fit_on in (calibration_fit.FIT_SETS, ("natural_fit",)):
        for set_name, signals in SIGNAL_SETS.items():
            model = calibration_fit.fit_calibrator(
                [r for name in fit_on for r in records[name]], signals, "whisper:tiny.en", sentiment
            )

            def confidence(r, model=model):
                return model.probability(r["signals"]) if r["heard"] else None

            threshold = natural_fit.choose_threshold(
                records["natural_validation"], records["dataset"], confidence
            )
            name = f"{set_name} on {' + '.join(fit_on)}"
            rows.append(gate_row(name, model, threshold if threshold is not None else 1.0, records))
            rows[-1]["rule_met"] = threshold is not None
    print(
        "| candidate | threshold | clean cov. / wrong | 10 dB cov. / wrong | dataset cov. / "
        "wrong (clean cov.) | ECE |"
    )
    print("|---|---|---|---|---|---|")
    for r in rows:
        met = "" if r.get("rule_met", True) else " (rule not met)"
        print(
            f"| {r['candidate']}{met} | {r['threshold']:.2f} | {r['clean_coverage']:.1%} / "
            f"{r['clean_wrong']:.1%} | {r['snr10_coverage']:.1%} / {r['snr10_wrong']:.1%} | "
            f"{r['dataset_coverage']:.1%} / {r['dataset_wrong']:.1%} "
            f"({r['dataset_clean_coverage']:.1%}) | {r['ece']:.3f} |"
        )
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "gate_candidates.json").write_text(json.dumps(rows, indent=1) + "\n")
    met = [r for r in rows[1:] if r["rule_met"]]
    if met:
        best = max(r["clean_coverage"] for r in met)
        tied = [r for r in met if r["clean_coverage"] >= best - 0.01]
        # ties: the larger 10 dB coverage, then the larger clean coverage
        chosen = max(tied, key=lambda r: (r["snr10_coverage"], r["clean_coverage"]))
        say(f"chosen by the rule: {chosen['candidate']} (threshold {chosen['threshold']:.2f})")
    if write:
        meta = calibration_fit.fit(results_dir=RESULTS / "gate", progress=say)
        say(f"calibrate: min_confidence {meta['figures']['threshold']}")
    return {"rows": rows}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    t = sub.add_parser("transcribe")
    t.add_argument("--settings", default=",".join(SETTINGS))
    t.add_argument("--workers", type=int, default=2)
    st = sub.add_parser("settings")
    st.add_argument("--settings", default=",".join(SETTINGS))
    tm = sub.add_parser("timing", help="interleaved Whisper time per clip of each setting")
    tm.add_argument("--settings", default=",".join(TIMING_SETTINGS))
    tm.add_argument("--clips", type=int, default=40)
    g = sub.add_parser("gate")
    g.add_argument("--write", action="store_true", help="also run voicereward calibrate's fit")
    g.add_argument("--before", default=str(CALIBRATOR_PATH), help="the calibrator to compare")
    args = parser.parse_args(argv)
    if args.command in ("transcribe", "settings", "timing"):
        unknown = set(args.settings.split(",")) - set(SETTINGS)
        if unknown:
            parser.error(f"unknown setting(s) {sorted(unknown)}; choose from {list(SETTINGS)}")
    if args.command == "transcribe":
        transcribe(args.settings.split(","), min(args.workers, 2))
    elif args.command == "settings":
        from voicereward.reward.calibration import default_calibrator

        rows = setting_rows(args.settings.split(","), default_calibrator())
        keep_timing(RESULTS / "asr_settings.json", rows)
        RESULTS.mkdir(parents=True, exist_ok=True)
        (RESULTS / "asr_settings.json").write_text(json.dumps(rows, indent=1) + "\n")
        print_settings(rows)
    elif args.command == "timing":
        result = timing(args.settings.split(","), args.clips)
        merge_timing(RESULTS / "asr_settings.json", result)
    else:
        gate(args.write, args.before)
    return 0


if __name__ == "__main__":
    sys.exit(main())
