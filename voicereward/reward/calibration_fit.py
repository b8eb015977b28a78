"""``voicereward calibrate``: fit the calibrated confidence on speech the product hears.

The gate (:class:`voicereward.reward.calibration.Calibrator`, signals
:data:`voicereward.reward.calibration.SIGNALS`) is fitted and chosen on synthesized clips:

- **fit** (the logistic regression, :data:`FIT_SETS`): the natural corpus's ``fit`` split
  (``corpora/natural/``, what a trainer might say; each text in one of its four voices,
  clean and at 10 dB, :func:`voicereward.reward.natural_fit.gate_clips`) and the 100
  dataset phrases as ``voicereward eval`` speaks them (espeak-ng ``en-us``, ``en-gb``,
  ``en-us+f3`` and ``hibari:heart``, clean and at 10 dB);
- **threshold** (the default ``min_confidence``): the lowest at which the natural
  ``validation`` split (its own voices) has a wrong sign on at most 3% of its clean and 5%
  of its 10 dB verdict clips, and the dataset clips on at most 4% (the corpus rule,
  ``corpora/natural/README.md``); the most coverage the rule allows. The dataset check is
  in-sample: those clips are in the fit, as the dataset phrases always were;
- the natural ``evaluation`` split and its voices (``piper:joe``, ``en-us+m7``) are never read.

Recognition is the slow part (about 0.4 s a clip on a free core) and does not depend on the
sentiment model, so transcripts are cached per clip and engine settings
(:class:`voicereward.reward.natural_fit.CachedTranscriber`, under the cache folder) and the
clips are kept there too: a refit after a new sentiment model only re-scores text, a few
minutes in all. Everything is deterministic (seeded noise, beam decoding, Newton's method).

The dataset-only helpers of the earlier fit (:func:`run_split`, :func:`report_groups`,
:func:`choose_threshold`) are kept for the scripts under ``eval/`` that use them.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import time
from collections import defaultdict
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from voicereward.corpora import CORPORA_DIR, load_dataset
from voicereward.reward import calibration, evaluation, natural_fit
from voicereward.reward.calibration import (
    SIGNALS,
    Calibrator,
    fit_logistic,
    reliability_bins,
)
from voicereward.speech import tts

# Fit and validation phrases rotate over their voices (each phrase in one voice); the test
# phrases are spoken by every neural voice and rotate over the espeak-ng test voices.
FIT_VOICES: tuple[str, ...] = tts.DEFAULT_VOICES
VALIDATION_VOICES: tuple[str, ...] = tts.EXTRA_VOICES
TEST_ESPEAK_VOICES: tuple[str, ...] = ("en-us+m7", "en-gb-x-gbclan+f1")
SEEN_NEURAL_VOICE = tts.HIBARI_VOICE
"""The neural voice in fit (even-numbered training phrases) and validation (odd-numbered)."""
SNRS_DB: tuple[float | None, ...] = (None, 10.0)
CALIBRATION_PHRASES_PATH = CORPORA_DIR / "calibration_phrases.csv"
HELDOUT_PATH = CORPORA_DIR / "heldout_feedback.csv"

TARGETS = {"clean": (0.03, 0.90), "snr10": (0.06, 0.60)}
"""Per condition: (largest wrong-sign rate, smallest coverage) of the issue's targets. The
threshold is chosen to meet the wrong-sign limits; the coverage is then reported."""

L2 = 1.0
"""Ridge penalty of the logistic regression (on standardised signals)."""


def read_phrases(path: str | os.PathLike) -> list[tts.SpokenPhrase]:
    """Labelled (+1/-1) phrases of a ``text,label,...`` CSV; neutral (0) rows are left out,
    since a clip with no right sign cannot teach P(sign right)."""
    with open(path, newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    return [tts.SpokenPhrase(r["text"], int(r["label"])) for r in rows if int(r["label"]) != 0]


def training_phrases() -> list[tts.SpokenPhrase]:
    """The fit and validation phrases: the dataset and the calibration list."""
    dataset = [tts.SpokenPhrase(p.text, p.label) for p in load_dataset()]
    return dataset + read_phrases(CALIBRATION_PHRASES_PATH)


FIT_SETS: tuple[str, ...] = ("natural_fit", "dataset")
"""The clip sets the logistic regression is fitted on: natural speech and the dataset, both
what the product hears (fitted on natural speech alone, the gate abstained on a third of the
dataset's clean clips)."""


def gate_clip_sets(folder: str | os.PathLike) -> dict[str, list[Any]]:
    """Every clip set of the gate's fit, by name: ``natural_fit`` and ``natural_validation``
    (:func:`natural_fit.gate_clips`) and ``dataset`` (the dataset as ``voicereward eval``
    speaks it, :func:`natural_fit.dataset_eval_clips`), kept in ``folder``."""
    folder = Path(folder)
    return {
        "natural_fit": natural_fit.gate_clips("fit", folder / "natural"),
        "natural_validation": natural_fit.gate_clips("validation", folder / "natural"),
        "dataset": natural_fit.dataset_eval_clips(folder / "dataset_eval"),
    }


# the transcript cache lives with the natural corpus's clips; these names are kept for callers
CachedTranscriber = natural_fit.CachedTranscriber
_engine_fingerprint = natural_fit.engine_fingerprint


def speak_split(
    phrases: Sequence[tts.SpokenPhrase],
    voices: Sequence[str],
    scratch: Path,
    split: str,
    rotate: bool = False,
) -> list[Any]:
    """Speak ``phrases`` in ``voices`` x :data:`SNRS_DB` into ``scratch`` and return the clips
    (``rotate``: phrase ``i`` is spoken by voice ``i mod len(voices)`` only, every voice
    represented at a third of the cost with three voices)."""
    for v, voice in enumerate(voices):
        chosen = [p for i, p in enumerate(phrases) if not rotate or i % len(voices) == v]
        tts.write_synthesized_set(
            chosen, _voice_folder(scratch, split, v), voices=[voice], snrs_db=SNRS_DB
        )
    return split_clips(scratch, split, len(voices))


def run_split(
    feedback: Any,
    phrases: Sequence[tts.SpokenPhrase],
    voices: Sequence[str],
    scratch: Path,
    split: str,
    rotate: bool = False,
    progress: Callable[[int], None] | None = None,
) -> list[dict[str, Any]]:
    """Speak ``phrases`` (:func:`speak_split`), run ``feedback`` ungated, and return one
    record per clip: split, voice, condition, text, label, signals, score, whether it was
    heard and whether its sign was right / wrong."""
    clips = speak_split(phrases, voices, scratch, split, rotate)
    return run_clips(feedback, clips, split, progress)


def run_clips(
    feedback: Any,
    clips: Sequence[Any],
    split: str,
    progress: Callable[[int, int], None] | None = None,
) -> list[dict[str, Any]]:
    """One record per clip of ``clips`` (:class:`voicereward.reward.evaluation.Clip`, or a
    :class:`~voicereward.reward.natural_fit.NaturalClip`, whose ``record_fields`` join its
    record), as :func:`run_split` returns them."""
    records = []
    for start in range(0, len(clips), 8):
        chunk = clips[start : start + 8]
        for clip, result in zip(chunk, feedback.batch([str(c.path) for c in chunk]), strict=True):
            records.append(
                {
                    "split": split,
                    "voice": clip.voice,
                    "condition": clip.condition,
                    "text": clip.text,
                    "label": clip.label,
                    "transcript": result.transcript,
                    "score": result.score,
                    "signals": result.signals,
                    "heard": result.signals is not None,
                    "right": result.score is not None and result.score * clip.label > 0,
                    "wrong": result.score is not None and result.score * clip.label < 0,
                    **(clip.record_fields() if hasattr(clip, "record_fields") else {}),
                }
            )
        if progress is not None:
            progress(len(records), len(clips))
    return records


def _voice_folder(scratch: Path, split: str, voice_index: int) -> Path:
    return scratch / split / f"voice{voice_index}"


def split_clips(scratch: Path, split: str, voice_count: int) -> list[Any]:
    """The clips :func:`run_split` spoke into ``scratch``, in the order of its records (for
    checks that hear them again while they are on disk)."""
    clips = []
    for v in range(voice_count):
        clips += evaluation.read_manifest(_voice_folder(scratch, split, v) / "manifest.csv")
    return clips


THRESHOLD_GROUP = "validation_neural"
"""The report group whose clips choose ``min_confidence``."""


def report_groups(records: Sequence[dict], held_out_family: Sequence[str]) -> dict[str, list]:
    """The clips not used for fitting, by split and voice family (the report's groups); the
    fit's clips are in none of them."""

    def family(split: str, voices: Sequence[str]) -> list[dict]:
        return [r for r in records if r["split"] == split and r["voice"] in voices]

    return {
        "validation_espeak": family("validation", VALIDATION_VOICES),
        THRESHOLD_GROUP: family("validation", (SEEN_NEURAL_VOICE,)),
        "test_espeak": family("test", TEST_ESPEAK_VOICES),
        "test_neural": family("test", (SEEN_NEURAL_VOICE,)),
        "test_heldout_family": family("test", held_out_family),
    }


def _matrix(records: Sequence[dict], signals: Sequence[str]) -> np.ndarray:
    return np.array([[r["signals"][name] for name in signals] for r in records], dtype=np.float64)


def gate_figures(
    records: Sequence[dict], confidences: Sequence[float | None], threshold: float | None
) -> dict[str, float]:
    """Coverage, wrong- and correct-sign rates over all clips, at a threshold (None: no gate)."""
    n = max(len(records), 1)
    answered = [
        r
        for r, p in zip(records, confidences, strict=True)
        if r["score"] is not None and (threshold is None or p is None or p >= threshold)
    ]
    return {
        "n": len(records),
        "coverage": len(answered) / n,
        "wrong_sign_rate": sum(r["wrong"] for r in answered) / n,
        "correct_sign_rate": sum(r["right"] for r in answered) / n,
    }


def choose_threshold(records: Sequence[dict], confidences: Sequence[float | None]) -> float:
    """The lowest threshold (0.00-1.00 in steps of 0.01) at which every condition of
    :data:`TARGETS` meets its wrong-sign limit on ``records``."""
    by_condition = _grouped(records, confidences, lambda r: r["condition"])
    for t in evaluation.THRESHOLDS:
        if all(
            gate_figures(*pairs, t)["wrong_sign_rate"] <= TARGETS[condition][0]
            for condition, pairs in by_condition.items()
            if condition in TARGETS
        ):
            return t
    return 1.0


def _grouped(
    records, confidences, key: Callable[[dict], str]
) -> dict[str, tuple[list[dict], list[float | None]]]:
    """``{key: (records, their confidences)}``, ready for :func:`gate_figures`."""
    groups: dict[str, tuple[list, list]] = defaultdict(lambda: ([], []))
    for r, p in zip(records, confidences, strict=True):
        groups[key(r)][0].append(r)
        groups[key(r)][1].append(p)
    return groups


def fit(
    out: str | os.PathLike | None = None,
    *,
    results_dir: str | os.PathLike | None = None,
    asr: str = "whisper",
    sentiment: str | None = None,
    use_cache: bool = True,
    progress: Callable[[str], None] | None = None,
    signals: Sequence[str] = SIGNALS,
    workers: int = 2,
) -> dict[str, Any]:
    """Fit the gate on the natural fit clips and the dataset's fit clips, choose its threshold
    on the natural validation clips by the corpus rule (:func:`natural_fit.choose_threshold`,
    the dataset clips of ``voicereward eval`` as its dataset check), measure, and write the
    calibrator JSON (and, with ``results_dir``, ``report.json`` and the reliability and
    risk-coverage PNGs).

    :param out: where to write the calibrator (default: the committed
        ``voicereward/data/calibrator.json``).
    :param results_dir: folder for the report and plots (``None``: none written).
    :param asr, sentiment: the components to calibrate (names as for ``VoiceFeedback``).
    :param use_cache: reuse cached transcripts of identical clips (and keep new ones).
    :param progress: called with a line of text now and then.
    :param signals: the calibrator's inputs (:data:`calibration.ALL_SIGNALS` names).
    :param workers: processes that transcribe uncached clips (Whisper only).
    :return: the calibrator's metadata.
    """
    from voicereward.reward.pipeline import VoiceFeedback
    from voicereward.speech.asr import load_engine

    say = progress or (lambda _line: None)
    started = time.perf_counter()
    engine = load_engine(asr)
    cache = natural_fit.transcript_cache(engine) if use_cache else None
    transcriber = CachedTranscriber(engine, cache)
    feedback = VoiceFeedback(transcriber, sentiment, min_confidence=None, calibrator=None)
    clips = gate_clip_sets(natural_fit.clip_folder())
    if asr == "whisper" and use_cache:
        every = [c.path for members in clips.values() for c in members]
        say(f"transcribing the clips not cached yet (of {len(every)})...")
        natural_fit.prefetch(every, transcriber, {}, workers, say)
    records = {name: run_clips(feedback, members, name) for name, members in clips.items()}
    transcriber.save()
    if "phrase_distance" in signals:
        natural_fit.add_phrase_distances([r for rs in records.values() for r in rs])
    model = fit_calibrator(
        [r for name in FIT_SETS for r in records[name]],
        signals,
        feedback.asr.name,
        feedback.sentiment.name,
    )

    def confidence(record):
        return model.probability(record["signals"]) if record["heard"] else None

    validation, dataset = records["natural_validation"], records["dataset"]
    threshold = natural_fit.choose_threshold(validation, dataset, confidence)
    rule_met = threshold is not None
    if threshold is None:  # nothing meets the rule: the validation limits alone
        threshold = natural_fit.choose_threshold(validation, [], confidence)
        threshold = 1.0 if threshold is None else threshold
    figures = natural_fit.summary(validation, dataset, confidence, threshold)
    figures["dataset"]["asr_exact_clean_espeak"] = natural_fit.exact_rate(
        [r for r in dataset if r["condition"] == "clean" and r["voice"] in FIT_VOICES]
    )
    metadata = {
        "created_by": "voicereward calibrate (voicereward.reward.calibration_fit.fit)",
        "seconds": round(time.perf_counter() - started, 1),
        "model": f"logistic regression on standardised signals, L2 {L2}",
        "sentiment_files": natural_fit.sentiment_files(),
        "splits": {
            "fit": {
                "natural": "corpora/natural/fit.csv (verdict texts)",
                "natural_voices": list(natural_fit.SPLIT_VOICES["fit"]),
                "natural_rotated_voices": list(natural_fit.FIT_ROTATED),
                "dataset": "the 100 dataset phrases, as voicereward eval speaks them",
                "dataset_voices": list(natural_fit.DATASET_VOICES),
                "clips_heard": sum(
                    r["heard"] and r["label"] != 0 for name in FIT_SETS for r in records[name]
                ),
            },
            "validation": {
                "natural": "corpora/natural/validation.csv",
                "voices": list(natural_fit.SPLIT_VOICES["validation"]),
                "use": "min_confidence (the corpus rule)",
            },
            "dataset_check": {
                "phrases": "the fit's dataset clips (in-sample, as voicereward eval hears them)",
                "voices": list(natural_fit.DATASET_VOICES),
                "use": "the rule's dataset limit on the wrong sign behind the gate",
            },
            "conditions": [tts.condition_name(s) for s in SNRS_DB],
        },
        "threshold_rule": "lowest threshold with wrong sign <= 3% (clean) and <= 5% (10 dB) "
        "of the natural validation verdict clips and <= 4% of the dataset clips",
        "rule_met": rule_met,
        "figures": figures,
    }
    model = dataclasses.replace(model, min_confidence=threshold, metadata=metadata)
    path = model.save(out or calibration.CALIBRATOR_PATH)
    say(f"wrote {path}: min_confidence {threshold:.2f}")
    if results_dir is not None:
        _write_results(
            Path(results_dir), model, {"natural_validation": validation, "dataset": dataset}
        )
    return metadata


def fit_calibrator(
    records: Sequence[dict], signals: Sequence[str], asr_engine: str, sentiment_model: str
) -> Calibrator:
    """The logistic regression on the heard verdict ``records`` (threshold 0: choose it)."""
    fitting = [r for r in records if r["heard"] and r["label"] != 0]
    x = _matrix(fitting, signals)
    mean, scale = x.mean(axis=0), x.std(axis=0)
    scale[scale < 1e-6] = 1.0
    coefficients, intercept = fit_logistic(
        (x - mean) / scale, np.array([r["right"] for r in fitting], dtype=float), L2
    )
    return Calibrator(
        signals=tuple(signals),
        mean=tuple(mean.tolist()),
        scale=tuple(scale.tolist()),
        coefficients=tuple(coefficients.tolist()),
        intercept=intercept,
        min_confidence=0.0,
        asr_engine=asr_engine,
        sentiment_model=sentiment_model,
    )


def _write_results(folder: Path, model: Calibrator, groups: dict[str, list[dict]]) -> None:
    """report.json, reliability.png and risk_coverage.png of the clips not used for fitting
    (``groups``: report name -> its records; no-verdict clips are left out of the plots)."""
    from voicereward.files import write_atomic

    folder.mkdir(parents=True, exist_ok=True)
    write_atomic(
        folder / "report.json", json.dumps({"calibrator": model.to_dict()}, indent=1) + "\n"
    )

    def confidence(r):
        return model.probability(r["signals"]) if r["heard"] else None

    bins, curves = {}, {}
    for name, members in groups.items():
        members = [r for r in members if r["label"] != 0]
        heard = [r for r in members if r["heard"]]
        bins[name] = reliability_bins([confidence(r) for r in heard], [r["right"] for r in heard])
        for condition in ("clean", "snr10"):
            subset = [r for r in members if r["condition"] == condition]
            stand_ins = [_AsFeedback(r, confidence(r)) for r in subset]
            curves[f"{name}, {condition}"] = evaluation.risk_coverage(
                stand_ins, [r["label"] for r in subset]
            )
    evaluation.plot_reliability(
        bins, folder / "reliability.png", "reliability on clips not used for fitting"
    )
    marks = {c: (limit, 0.0) for c, limit in natural_fit.VALIDATION_MAX_WRONG.items()}
    evaluation.plot_risk_coverage(curves, folder / "risk_coverage.png", marks=marks)


@dataclasses.dataclass(frozen=True)
class _AsFeedback:
    """A clip record shaped like an ungated :class:`voicereward.reward.pipeline.Feedback`."""

    record: dict
    confidence: float | None

    @property
    def score(self):
        return self.record["score"]

    @property
    def reward(self):
        return self.record["score"]

    @property
    def reason(self):
        return None
