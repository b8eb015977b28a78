"""``voicereward calibrate``: fit the calibrated confidence on synthesized clips, voices held out.

Three splits, so that no figure is measured on a clip the calibrator or its threshold saw:

- **fit** (the logistic regression): :data:`FIT_VOICES` (espeak-ng) speaking the
  :func:`training_phrases` (the 100 dataset phrases and ``corpora/calibration_phrases.csv``,
  feedback phrases written for this and found in no other list), clean and at 10 dB; and the
  neural voice :data:`SEEN_NEURAL_VOICE` speaking the even-numbered half of those phrases;
- **validation** (the default ``min_confidence``): :data:`VALIDATION_VOICES` (other espeak-ng
  voices) speaking the same phrases, and :data:`SEEN_NEURAL_VOICE` speaking the other half.
  The threshold is the lowest one at which every condition of the *neural* validation clips
  meets its wrong-sign limit (:data:`TARGETS`), i.e. the most coverage those limits allow:
  the gate is for people, and the neural voice is the nearest to a person's speech that
  ships here (espeak-ng's formant voices mishear two to three times as often; their
  validation figures are reported beside it);
- **test** (reported only): the held-out phrases (``corpora/heldout_feedback.csv``, labelled
  ones) spoken by :data:`TEST_ESPEAK_VOICES` (used nowhere else), by the neural voice of the
  fit (its phrases held out) and by the neural voice family held out of fitting and
  validation altogether (``piper:joe``, when the ``piper`` extra is installed), each reported
  on its own.

Recognition is the slow part and does not depend on the sentiment model, so transcripts are
cached per clip (under the cache folder, by the clip's samples and the engine's name and
options): a refit after a new sentiment model only re-scores text, a few minutes in all.
Everything is deterministic (seeded noise, beam decoding, Newton's method).
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import json
import os
import tempfile
import threading
import time
from collections import defaultdict
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from voicereward.corpora import CORPORA_DIR, load_dataset
from voicereward.reward import calibration, evaluation
from voicereward.reward.calibration import (
    SIGNALS,
    Calibrator,
    expected_calibration_error,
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

GROUP_LABELS = {
    "validation_espeak": "validation, espeak-ng",
    "validation_neural": f"validation, {SEEN_NEURAL_VOICE} (other phrases)",
    "test_espeak": "test, unseen espeak-ng",
    "test_neural": f"test, {SEEN_NEURAL_VOICE}",
    "test_heldout_family": "test, held-out neural family",
}
"""How the plots name the report's groups (all on clips not used for fitting)."""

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


class CachedTranscriber:
    """An ASR engine whose transcripts are kept on disk per clip (by its samples' hash).

    :param engine: the engine (its ``name`` and options fix the cache file).
    :param path: the JSON cache file; ``None`` keeps nothing.
    """

    def __init__(self, engine: Any, path: str | os.PathLike | None) -> None:
        self.engine = engine
        self.name = engine.name
        self.path = Path(path) if path else None
        self._lock = threading.Lock()
        self._known: dict[str, dict] = {}
        if self.path is not None and self.path.is_file():
            self._known = json.loads(self.path.read_text(encoding="utf-8"))

    def transcribe(self, audio: np.ndarray, sample_rate: int | None = None) -> Any:
        from voicereward.speech.asr import Transcript

        key = hashlib.sha1(np.ascontiguousarray(audio, dtype=np.float32).tobytes()).hexdigest()
        with self._lock:
            known = self._known.get(key)
        if known is not None:
            return Transcript(**{**known, "alternatives": tuple(known["alternatives"])})
        transcript = self.engine.transcribe(audio, sample_rate)
        with self._lock:
            self._known[key] = dataclasses.asdict(transcript)
        return transcript

    def transcribe_batch(self, audios: Sequence[np.ndarray], sample_rate: int | None = None):
        return [self.transcribe(audio, sample_rate) for audio in audios]

    def save(self) -> None:
        if self.path is not None:
            from voicereward.files import write_atomic

            with self._lock:
                write_atomic(self.path, json.dumps(self._known))


def _engine_fingerprint(engine: Any) -> str:
    """The engine's name and the options that change what it hears."""
    options = {
        key: repr(value)
        for key, value in sorted(vars(engine).items())
        if isinstance(value, (int, float, str, tuple, type(None))) or key == "hint_tokens"
    }
    return hashlib.sha1(f"{engine.name}|{options}".encode()).hexdigest()[:12]


def run_split(
    feedback: Any,
    phrases: Sequence[tts.SpokenPhrase],
    voices: Sequence[str],
    scratch: Path,
    split: str,
    rotate: bool = False,
    progress: Callable[[int], None] | None = None,
) -> list[dict[str, Any]]:
    """Speak ``phrases`` in ``voices`` x :data:`SNRS_DB`, run ``feedback`` ungated, and
    return one record per clip: split, voice, condition, text, label, signals, score,
    whether it was heard and whether its sign was right / wrong.

    ``rotate``: phrase ``i`` is spoken by voice ``i mod len(voices)`` only (every voice
    represented at a third of the cost with three voices)."""
    for v, voice in enumerate(voices):
        chosen = [p for i, p in enumerate(phrases) if not rotate or i % len(voices) == v]
        tts.write_synthesized_set(
            chosen, _voice_folder(scratch, split, v), voices=[voice], snrs_db=SNRS_DB
        )
    clips = split_clips(scratch, split, len(voices))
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


def _report(records, confidences, threshold, strict_threshold) -> dict[str, Any]:
    """Figures of one group: always answering, at the threshold and at ``strict_threshold``
    (``strict``: the one the espeak-ng validation clips would choose, for users who want
    fewer wrong signs); per condition, per voice and condition; ECE over the heard clips."""
    heard = [(r, p) for r, p in zip(records, confidences, strict=True) if r["heard"]]
    out: dict[str, Any] = {
        "ece": expected_calibration_error([p for _, p in heard], [r["right"] for r, _ in heard])
        if heard
        else None,
        "heard": len(heard),
    }
    for name, key in (
        ("by_condition", lambda r: r["condition"]),
        ("by_voice_condition", lambda r: f"{r['voice']}/{r['condition']}"),
    ):
        out[name] = {
            group: {
                "always_answer": gate_figures(*pairs, None),
                "gated": gate_figures(*pairs, threshold),
                "strict": gate_figures(*pairs, strict_threshold),
            }
            for group, pairs in sorted(_grouped(records, confidences, key).items())
        }
    for condition, figures in out["by_condition"].items():
        if condition in TARGETS:
            max_wrong, min_coverage = TARGETS[condition]
            gated = figures["gated"]
            figures["target"] = {
                "max_wrong_sign_rate": max_wrong,
                "min_coverage": min_coverage,
                "met": gated["wrong_sign_rate"] <= max_wrong and gated["coverage"] >= min_coverage,
            }
    return out


def fit(
    out: str | os.PathLike | None = None,
    *,
    results_dir: str | os.PathLike | None = None,
    asr: str = "whisper",
    sentiment: str | None = None,
    use_cache: bool = True,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Fit, choose the threshold, measure, and write the calibrator JSON (and, with
    ``results_dir``, ``report.json`` and the reliability and risk-coverage PNGs).

    :param out: where to write the calibrator (default: the committed
        ``voicereward/data/calibrator.json``).
    :param results_dir: folder for the report and plots (``None``: none written).
    :param asr, sentiment: the components to calibrate (names as for ``VoiceFeedback``).
    :param use_cache: reuse cached transcripts of identical clips.
    :param progress: called with a line of text now and then.
    :return: the calibrator's metadata.
    """
    from voicereward.resources import cache_dir
    from voicereward.reward.pipeline import VoiceFeedback
    from voicereward.speech.asr import load_engine

    say = progress or (lambda _line: None)
    started = time.perf_counter()
    engine = load_engine(asr)
    cache = cache_dir() / "calibration" / f"asr-{_engine_fingerprint(engine)}.json"
    transcriber = CachedTranscriber(engine, cache if use_cache else None)
    feedback = VoiceFeedback(transcriber, sentiment, min_confidence=None, calibrator=None)
    neural = tts.neural_voices()
    held_out_family = tuple(v for v in neural if v != SEEN_NEURAL_VOICE)
    heldout = read_phrases(HELDOUT_PATH)
    training = training_phrases()
    plan = [
        ("fit", training, FIT_VOICES, True),
        ("fit", training[0::2], (SEEN_NEURAL_VOICE,), False),
        ("validation", training, VALIDATION_VOICES, True),
        ("validation", training[1::2], (SEEN_NEURAL_VOICE,), False),
        ("test", heldout, neural, False),
        ("test", heldout, TEST_ESPEAK_VOICES, True),
    ]
    records: list[dict] = []

    def on_clips(done: int, total: int) -> None:
        if done % 96 == 0 or done == total:
            transcriber.save()  # a killed run keeps what it heard
            say(f"  {done}/{total} clips, {time.perf_counter() - started:.0f} s")

    with tempfile.TemporaryDirectory(prefix="voicereward-calibrate-") as scratch:
        for split, phrases, voices, rotate in plan:
            say(f"{split}: {len(phrases)} phrases, voices {', '.join(voices)}")
            folder = Path(scratch) / f"{split}-{len(records)}"
            records += run_split(feedback, phrases, voices, folder, split, rotate, on_clips)
    fitting = [r for r in records if r["split"] == "fit" and r["heard"]]
    x = _matrix(fitting, SIGNALS)
    mean, scale = x.mean(axis=0), x.std(axis=0)
    scale[scale < 1e-6] = 1.0
    coefficients, intercept = fit_logistic(
        (x - mean) / scale, np.array([r["right"] for r in fitting], dtype=float), L2
    )
    model = Calibrator(
        signals=SIGNALS,
        mean=tuple(mean.tolist()),
        scale=tuple(scale.tolist()),
        coefficients=tuple(coefficients.tolist()),
        intercept=intercept,
        min_confidence=0.0,
        asr_engine=feedback.asr.name,
        sentiment_model=feedback.sentiment.name,
    )

    def confidences(rs):
        return [model.probability(r["signals"]) if r["heard"] else None for r in rs]

    groups = report_groups(records, held_out_family)
    validation = groups[THRESHOLD_GROUP]
    threshold = choose_threshold(validation, confidences(validation))
    espeak = groups["validation_espeak"]
    strict_threshold = choose_threshold(espeak, confidences(espeak))
    reports = {
        name: _report(rs, confidences(rs), threshold, strict_threshold)
        for name, rs in groups.items()
        if rs
    }
    metadata = {
        "created_by": "voicereward calibrate (voicereward.reward.calibration_fit.fit)",
        "seconds": round(time.perf_counter() - started, 1),
        "model": f"logistic regression on standardised signals, L2 {L2}",
        "splits": {
            "fit": {
                "voices": list(FIT_VOICES),
                "phrases": "dataset + calibration_phrases.csv",
                "neural_voice": SEEN_NEURAL_VOICE,
                "neural_phrases": "the even-numbered half of the same",
                "clips_heard": len(fitting),
            },
            "validation": {
                "voices": list(VALIDATION_VOICES),
                "phrases": "dataset + calibration_phrases.csv",
                "neural_voice": SEEN_NEURAL_VOICE,
                "neural_phrases": "the odd-numbered half of the same",
                "use": "min_confidence, on the neural voice's clips",
            },
            "test": {
                "voices": list(TEST_ESPEAK_VOICES + neural),
                "held_out_family": list(held_out_family),
                "phrases": "heldout_feedback.csv (labelled)",
                "use": "reported only",
            },
            "conditions": [tts.condition_name(s) for s in SNRS_DB],
        },
        "threshold_rule": "lowest threshold meeting the wrong-sign limit in every condition of "
        "the neural validation clips",
        "strict_threshold": strict_threshold,
        "strict_threshold_rule": "the same on the espeak-ng validation clips (reported only)",
        "targets": {
            k: {"max_wrong_sign_rate": v[0], "min_coverage": v[1]} for k, v in TARGETS.items()
        },
        "ece": {name: report["ece"] for name, report in reports.items()},
        "by_condition": {name: report["by_condition"] for name, report in reports.items()},
    }
    model = dataclasses.replace(model, min_confidence=threshold, metadata=metadata)
    path = model.save(out or calibration.CALIBRATOR_PATH)
    say(f"wrote {path}: min_confidence {threshold:.2f}")
    if results_dir is not None:
        _write_results(Path(results_dir), model, reports, groups, confidences)
    return metadata


def _write_results(folder: Path, model: Calibrator, reports, groups, confidences) -> None:
    """report.json, reliability.png and risk_coverage.png of the clips not used for fitting
    (``groups``: report name -> its records)."""
    from voicereward.files import write_atomic

    folder.mkdir(parents=True, exist_ok=True)
    write_atomic(
        folder / "report.json",
        json.dumps({"calibrator": model.to_dict(), "reports": reports}, indent=1) + "\n",
    )
    bins, curves = {}, {}
    for name, members in groups.items():
        if not members:
            continue
        label = GROUP_LABELS.get(name, name)
        ps = confidences(members)
        heard = [(r, p) for r, p in zip(members, ps, strict=True) if r["heard"]]
        bins[label] = reliability_bins([p for _, p in heard], [r["right"] for r, _ in heard])
        for condition in ("clean", "snr10"):
            subset = [
                (r, p) for r, p in zip(members, ps, strict=True) if r["condition"] == condition
            ]
            stand_ins = [_AsFeedback(r, p) for r, p in subset]
            curves[f"{label}, {condition}"] = evaluation.risk_coverage(
                stand_ins, [r["label"] for r, _ in subset]
            )
    evaluation.plot_reliability(
        bins, folder / "reliability.png", "reliability on clips not used for fitting"
    )
    evaluation.plot_risk_coverage(
        curves, folder / "risk_coverage.png", marks={c: v for c, v in TARGETS.items()}
    )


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
