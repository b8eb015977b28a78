"""ASR benchmark: engine x voice x noise -> exact sentence matches, WER, latency, load, RSS.

Speech is synthesized with espeak-ng (:mod:`voicereward.speech.tts`), so the run is reproducible and
offline. Each engine runs in its own fresh process, so its load time and peak RSS are its own.
Latency is wall-clock seconds per utterance (``p50``/``p95``) and the process CPU time per
utterance (``cpu50``, all threads), which is less distorted when other jobs share the cores.
"Exact" compares :func:`voicereward.speech.asr.text.normalize_text` of the transcript and of the
phrase (lower case, punctuation dropped, contractions kept as spoken).

Examples::

    python eval/asr_bench.py --quick                          # a few phrases, one voice
    python eval/asr_bench.py                                  # 100 phrases x 3 voices x clean/10 dB
    python eval/asr_bench.py --engine whisper:model=tiny.en,window_seconds=10 --snr clean
    python eval/asr_bench.py --set heldout --engine whisper:vocabulary=dataset

Engine specs are ``name[:option=value,...]``; values are parsed as int, float, ``none``,
``true``/``false`` or strings; ``vocabulary=dataset`` means the 100 dataset phrases and
``vocabulary=none`` no hint. Results go to a JSON file (``--json``) as well as the table.
"""

from __future__ import annotations

import argparse
import csv
import json
import multiprocessing
import os
import resource
import statistics
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from voicereward.corpora import load_dataset  # noqa: E402
from voicereward.resources import corpus_file  # noqa: E402
from voicereward.speech.asr.text import normalize_text, word_error_rate  # noqa: E402
from voicereward.speech.audio import add_noise  # noqa: E402
from voicereward.speech.tts import DEFAULT_VOICES, condition_name, synthesize  # noqa: E402

HELDOUT_PATH = corpus_file("heldout_feedback.csv")
NOISE_SEED = 1234


@dataclass(frozen=True)
class Clip:
    """One synthesized utterance of the benchmark."""

    text: str
    voice: str
    condition: str
    audio: object  # np.ndarray; typed loosely to keep this module's import light


@dataclass(frozen=True)
class Cell:
    """Scores of one engine on one (phrase set, voice, condition)."""

    engine: str
    phrase_set: str
    voice: str
    condition: str
    clips: int
    exact: float
    wer: float
    p50_s: float
    p95_s: float
    cpu_p50_s: float
    no_speech: int


def parse_engine_spec(spec: str) -> tuple[str, dict]:
    """``"whisper:model=tiny.en,beam_size=1"`` -> ``("whisper", {...})``."""
    name, _, option_text = spec.partition(":")
    options: dict = {}
    for item in filter(None, option_text.split(",")):
        key, _, raw = item.partition("=")
        options[key.strip()] = _parse_value(raw.strip())
    return name, options


def _parse_value(raw: str):
    lowered = raw.lower()
    if lowered in ("none", "null"):
        return None
    if lowered in ("true", "false"):
        return lowered == "true"
    for kind in (int, float):
        try:
            return kind(raw)
        except ValueError:
            pass
    return raw


def phrase_texts(phrase_set: str, limit: int | None) -> list[str]:
    """The phrases of ``dataset`` or ``heldout`` (every k-th one when ``limit`` is smaller)."""
    if phrase_set == "dataset":
        texts = [phrase.text for phrase in load_dataset()]
    elif phrase_set == "heldout":
        with open(HELDOUT_PATH, newline="", encoding="utf-8") as handle:
            texts = [row["text"] for row in csv.DictReader(handle)]
    else:
        raise SystemExit(f"unknown phrase set {phrase_set!r}: use dataset or heldout")
    if limit is not None and limit < len(texts):
        step = len(texts) / limit
        texts = [texts[int(i * step)] for i in range(limit)]
    return texts


def synthesize_clips(texts: list[str], voices: list[str], snrs: list[float | None]) -> list[Clip]:
    """Every text in every voice and noise condition (noise seeded per clip)."""
    clips = []
    for voice in voices:
        for index, text in enumerate(texts):
            clean = synthesize(text, voice)
            for snr in snrs:
                audio = clean if snr is None else add_noise(clean, snr, NOISE_SEED + index)
                clips.append(Clip(text, voice, condition_name(snr), audio))
    return clips


def run_engine(name: str, options: dict, clips: list[Clip], queue) -> None:
    """Child process: load the engine, transcribe every clip, report through ``queue``."""
    from voicereward.speech.asr import load_engine

    started = time.perf_counter()
    engine = load_engine(name, **options)
    load_seconds = time.perf_counter() - started
    engine.transcribe(clips[0].audio, 16000)  # warm-up: first-call allocations
    results = []
    for clip in clips:
        cpu_before = time.process_time()
        transcript = engine.transcribe(clip.audio, 16000)
        cpu_seconds = time.process_time() - cpu_before
        results.append((transcript.text, transcript.seconds, transcript.reason, cpu_seconds))
    peak_rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    queue.put(
        {"engine": engine.name, "load_s": load_seconds, "rss_mb": peak_rss_mb, "results": results}
    )


def measure(spec: str, clips: list[Clip]) -> dict:
    """Run one engine spec in a fresh process; return its raw results."""
    name, options = parse_engine_spec(spec)
    context = multiprocessing.get_context("spawn")
    queue = context.Queue()
    process = context.Process(target=run_engine, args=(name, options, clips, queue))
    process.start()
    report = queue.get()
    process.join()
    return report


def score(spec: str, phrase_set: str, clips: list[Clip], report: dict) -> list[Cell]:
    """Per (voice, condition) cells, plus an ``all`` cell."""
    groups: dict[tuple[str, str], list[int]] = {}
    for index, clip in enumerate(clips):
        groups.setdefault((clip.voice, clip.condition), []).append(index)
        groups.setdefault(("all", clip.condition), []).append(index)
    groups[("all", "all")] = list(range(len(clips)))
    cells = []
    for (voice, condition), indices in groups.items():
        references = [clips[i].text for i in indices]
        hypotheses = [report["results"][i][0] for i in indices]
        seconds = sorted(report["results"][i][1] for i in indices)
        exact = sum(
            normalize_text(r) == normalize_text(h)
            for r, h in zip(references, hypotheses, strict=True)
        )
        cells.append(
            Cell(
                engine=spec,
                phrase_set=phrase_set,
                voice=voice,
                condition=condition,
                clips=len(indices),
                exact=exact / len(indices),
                wer=word_error_rate(references, hypotheses),
                p50_s=statistics.median(seconds),
                p95_s=seconds[min(len(seconds) - 1, int(0.95 * len(seconds)))],
                cpu_p50_s=statistics.median(report["results"][i][3] for i in indices),
                no_speech=sum(report["results"][i][2] is not None for i in indices),
            )
        )
    return cells


def print_table(cells: list[Cell], reports: dict[str, dict]) -> None:
    header = (
        f"{'engine':44} {'set':8} {'voice':18} {'cond':6} {'n':>4} {'exact%':>7} {'WER%':>6}"
        f" {'p50ms':>6} {'p95ms':>6} {'cpu50':>6} {'empty':>5}"
    )
    print(header)
    print("-" * len(header))
    for cell in cells:
        print(
            f"{cell.engine[:44]:44} {cell.phrase_set:8} {cell.voice[:18]:18} {cell.condition:6}"
            f" {cell.clips:4d} {100 * cell.exact:7.1f} {100 * cell.wer:6.1f}"
            f" {1000 * cell.p50_s:6.0f} {1000 * cell.p95_s:6.0f} {1000 * cell.cpu_p50_s:6.0f}"
            f" {cell.no_speech:5d}"
        )
    print()
    for spec, report in reports.items():
        print(f"{spec}: load {report['load_s']:.2f} s, peak RSS {report['rss_mb']:.0f} MB")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--engine", action="append", help="engine spec (repeatable); default: whisper"
    )
    parser.add_argument("--voices", default=",".join(DEFAULT_VOICES), help="comma-separated")
    parser.add_argument(
        "--snr", default="clean,10", help="comma-separated conditions: clean or an SNR in dB"
    )
    parser.add_argument("--set", default="dataset", help="dataset, heldout, or dataset,heldout")
    parser.add_argument("--phrases", type=int, help="use only this many phrases per set")
    parser.add_argument("--quick", action="store_true", help="10 phrases, one voice, clean+10")
    parser.add_argument("--json", type=Path, help="write all cells and reports here")
    parser.add_argument(
        "--misses", type=int, default=0, help="print up to this many wrong transcripts per run"
    )
    args = parser.parse_args(argv)
    if args.quick:
        args.phrases, args.voices = 10, DEFAULT_VOICES[0]
    return args


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    specs = args.engine or ["whisper"]
    voices = args.voices.split(",")
    snrs = [None if item == "clean" else float(item) for item in args.snr.split(",")]
    load_before = os.getloadavg()
    all_cells: list[Cell] = []
    reports: dict[str, dict] = {}
    for phrase_set in args.set.split(","):
        clips = synthesize_clips(phrase_texts(phrase_set, args.phrases), voices, snrs)
        for spec in specs:
            report = measure(spec, clips)
            reports[f"{spec} [{phrase_set}]"] = {k: v for k, v in report.items() if k != "results"}
            all_cells.extend(score(spec, phrase_set, clips, report))
            misses = [
                (clip.voice, clip.condition, clip.text, text)
                for clip, (text, *_rest) in zip(clips, report["results"], strict=True)
                if normalize_text(clip.text) != normalize_text(text)
            ]
            for miss in misses[: args.misses]:
                print("  miss:", *miss, sep=" | ")
    load_after = os.getloadavg()
    print_table(all_cells, reports)
    print(f"load average before {load_before[0]:.2f}, after {load_after[0]:.2f} (1 min)")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        payload = {
            "cells": [asdict(cell) for cell in all_cells],
            "engines": reports,
            "load_average": {"before": load_before, "after": load_after},
            "cpu_count": os.cpu_count(),
        }
        args.json.write_text(json.dumps(payload, indent=2))


if __name__ == "__main__":
    main()
