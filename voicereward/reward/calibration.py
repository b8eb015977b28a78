"""Calibrated confidence: the probability that a feedback value has the right sign.

For an RL learner a reward of the wrong sign is the harmful failure; no feedback only costs
the trainer a repeat. :class:`Calibrator` turns signals the pipeline already has about one
utterance into the estimated probability that the sign of its feedback value is right, so that
:class:`voicereward.reward.pipeline.VoiceFeedback` can abstain when that probability is low. The
signals (:data:`SIGNALS`), all cheap:

- ``avg_logprob``: Whisper's mean log-probability per token of the chosen transcript;
- ``no_speech_prob``: Whisper's probability that the clip holds no speech;
- ``nbest_agreement``: whether the next-best hypotheses mean the same: the mean over the
  chosen transcript and its alternatives of ``sign(score) * score_h`` (1: all strongly of the
  same sign; below 0: the alternatives lean the other way, e.g. "Good" vs "No good");
- ``magnitude``: ``|score|``, how sure the sentiment model is;
- ``snr_db``: a signal-to-noise estimate, loud frames against quiet ones;
- ``log_seconds``: log of the clip's length after trimming silence.

Measured too, for refits and older files (:data:`ALL_SIGNALS`), but not fitted by default:
``phrase_distance`` (the phoneme distance, 0-1, from the transcript to the nearest dataset
phrase, :class:`voicereward.speech.asr.snap.PhraseSnapper`; the pipeline computes it only for
a calibrator that uses it, since it needs espeak-ng's phonemiser) and ``words_per_second``
(transcript words per second of speech). Fitted on natural trainer speech as well as the
dataset, neither raised the covered share of the natural validation clips within the
wrong-sign limits (``eval/results/natural/``); the old fit on dataset phrases alone, with
the phoneme distance, abstained on most long clear sentences.

The model is a logistic regression on the standardised signals, fitted by
``voicereward calibrate`` (:mod:`voicereward.reward.calibration_fit`) on synthesized clips of
natural trainer speech and of the dataset, and
committed as a small JSON file (``voicereward/data/calibrator.json``) with its metadata: the
ASR engine and sentiment model it was fitted for (it applies to no other pair), the voices
and phrases of each split, the chosen ``min_confidence`` and the figures measured on held-out
voices. Logistic regression keeps the estimate monotone in every signal, and says which signal
pulled a low estimate down (:meth:`Calibrator.weakest_signal`), which the abstention's reason
names.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from voicereward import resources
from voicereward.corpora import count_words
from voicereward.errors import UserError
from voicereward.speech.audio import SAMPLE_RATE, trim_silence

CALIBRATOR_PATH = resources.DATA_DIR / "calibrator.json"
PHRASES_CALIBRATOR_PATH = resources.DATA_DIR / "calibrator_phrases.json"
"""The gate of before issue 28, fitted on the 100 dataset phrases (with the phoneme distance to
them as a signal): for a trainer who says only those phrases (``calibrator="phrases"``), it
answers more of them; on natural speech it gives too many wrong signs."""

PHRASES_SIGNALS: tuple[str, ...] = (
    "avg_logprob",
    "no_speech_prob",
    "nbest_agreement",
    "magnitude",
    "phrase_distance",
    "log_seconds",
    "snr_db",
)
"""The signals of that earlier gate (:data:`PHRASES_CALIBRATOR_PATH`), in its coefficient
order: the candidate ``old7`` of the natural corpus's comparison."""

ALL_SIGNALS: tuple[str, ...] = (
    "avg_logprob",
    "no_speech_prob",
    "nbest_agreement",
    "magnitude",
    "phrase_distance",
    "log_seconds",
    "snr_db",
    "words_per_second",
)
"""Every signal a calibrator file may list (older files use some that newer fits drop)."""

SIGNALS: tuple[str, ...] = (
    "avg_logprob",
    "no_speech_prob",
    "nbest_agreement",
    "magnitude",
    "snr_db",
    "log_seconds",
)
"""The signals ``voicereward calibrate`` fits, in coefficient order: no distance to the
dataset's phrases; chosen by the natural corpus's rule among sets with and without
``phrase_distance``, ``log_seconds`` and ``words_per_second``
(``eval/results/natural/README.md``)."""

SIGNAL_LABELS = {
    "avg_logprob": "ASR token log-probability",
    "no_speech_prob": "ASR no-speech probability",
    "nbest_agreement": "n-best sentiment agreement",
    "magnitude": "sentiment magnitude",
    "phrase_distance": "phoneme distance to the nearest dataset phrase",
    "log_seconds": "log speech seconds",
    "snr_db": "SNR estimate (dB)",
    "words_per_second": "transcript words per speech second",
}
"""How a reason string names each signal."""

_FRAME_SECONDS = 0.02
_SNR_RANGE_DB = (0.0, 40.0)


class CalibrationError(UserError):
    """A calibrator file is missing or unreadable; the message says how to make one."""


def estimate_snr_db(samples: np.ndarray, sample_rate: int = SAMPLE_RATE) -> float:
    """A rough SNR: the energy of the loudest 10% of 20 ms frames over the quietest 10%.

    Pauses between words carry only the noise floor, so the ratio falls as noise rises; the
    result is clipped to 0-40 dB (digital silence would make it infinite).
    """
    frame = max(1, int(_FRAME_SECONDS * sample_rate))
    usable = samples[: samples.size // frame * frame].astype(np.float64)
    if usable.size < 2 * frame:
        return _SNR_RANGE_DB[0]
    energy = np.mean(usable.reshape(-1, frame) ** 2, axis=1)
    loud, quiet = np.percentile(energy, 90), np.percentile(energy, 10)
    ratio_db = 10.0 * math.log10((loud + 1e-12) / (quiet + 1e-12))
    return float(np.clip(ratio_db, *_SNR_RANGE_DB))


def measure_signals(
    samples: np.ndarray,
    transcript: Any,
    score: float,
    alternative_scores: Sequence[float],
    phrase_distance: float | None = None,
) -> dict[str, float]:
    """The calibrator's signals for one utterance with a transcript.

    :param samples: the 16 kHz clip.
    :param transcript: its :class:`voicereward.speech.asr.Transcript` (``avg_logprob`` and
        ``no_speech_prob`` may be ``None`` for engines without them: then 0).
    :param score: the sentiment score of the transcript.
    :param alternative_scores: the sentiment scores of ``transcript.alternatives``.
    :param phrase_distance: phoneme distance of the transcript to the nearest dataset phrase,
        for calibrators that use it (it needs espeak-ng's phonemiser); ``None``: left out.
    """
    sign = 1.0 if score >= 0 else -1.0
    scores = [score, *alternative_scores]
    speech_seconds = trim_silence(samples).size / SAMPLE_RATE
    words = count_words(str(transcript.text))
    signals = {
        "avg_logprob": float(transcript.avg_logprob or 0.0),
        "no_speech_prob": float(transcript.no_speech_prob or 0.0),
        "nbest_agreement": float(np.mean([sign * s for s in scores])),
        "magnitude": abs(float(score)),
        "log_seconds": math.log(speech_seconds + 0.05),
        "snr_db": estimate_snr_db(samples),
        # a rate, not a length: long clear sentences are not penalised for their length,
        # while a few words over a long clip (or many over a short one) look misheard
        "words_per_second": words / (speech_seconds + 0.25),
    }
    if phrase_distance is not None:
        signals["phrase_distance"] = float(phrase_distance)
    return signals


@dataclass(frozen=True)
class Calibrator:
    """A logistic regression from standardised signals to P(sign right).

    :param signals: signal names, in coefficient order.
    :param mean, scale: the standardisation of each signal (from the fitting clips).
    :param coefficients, intercept: the logistic regression on standardised signals.
    :param min_confidence: the threshold chosen on the validation clips (the default gate).
    :param asr_engine, sentiment_model: the component names it was fitted for.
    :param metadata: everything else recorded at fitting (splits, figures, command).
    """

    signals: tuple[str, ...]
    mean: tuple[float, ...]
    scale: tuple[float, ...]
    coefficients: tuple[float, ...]
    intercept: float
    min_confidence: float
    asr_engine: str
    sentiment_model: str
    metadata: Mapping[str, Any] = field(default_factory=dict)

    def uses(self, signal: str) -> bool:
        """Whether ``signal`` is one of its inputs (``phrase_distance`` costs a phonemiser)."""
        return signal in self.signals

    def applies_to(self, asr_engine: str, sentiment_model: str) -> bool:
        """Whether it was fitted for this engine and sentiment model (no other pair)."""
        return asr_engine == self.asr_engine and sentiment_model == self.sentiment_model

    def _contributions(self, values: Mapping[str, float]) -> np.ndarray:
        x = np.array([values[name] for name in self.signals], dtype=np.float64)
        return np.asarray(self.coefficients) * (x - np.asarray(self.mean)) / np.asarray(self.scale)

    def probability(self, values: Mapping[str, float]) -> float:
        """P(sign right) for one utterance's signals."""
        logit = self.intercept + float(np.sum(self._contributions(values)))
        return 1.0 / (1.0 + math.exp(-max(-50.0, min(50.0, logit))))

    def weakest_signal(self, values: Mapping[str, float]) -> str:
        """The signal that pulls the estimate down most, as a phrase with its value."""
        name = self.signals[int(np.argmin(self._contributions(values)))]
        return f"{SIGNAL_LABELS.get(name, name)} {values[name]:.2f}"

    def to_dict(self) -> dict[str, Any]:
        return {
            "signals": list(self.signals),
            "mean": list(self.mean),
            "scale": list(self.scale),
            "coefficients": list(self.coefficients),
            "intercept": self.intercept,
            "min_confidence": self.min_confidence,
            "asr_engine": self.asr_engine,
            "sentiment_model": self.sentiment_model,
            "metadata": dict(self.metadata),
        }

    def save(self, path: str | os.PathLike = CALIBRATOR_PATH) -> Path:
        from voicereward.files import write_atomic

        return write_atomic(path, json.dumps(self.to_dict(), indent=1) + "\n")

    @classmethod
    def load(cls, path: str | os.PathLike = CALIBRATOR_PATH) -> Calibrator:
        """Read a calibrator JSON file.

        :raises CalibrationError: the file is missing or not a calibrator.
        """
        try:
            data = json.loads(Path(path).read_text(encoding="utf-8"))
            calibrator = cls(
                signals=tuple(data["signals"]),
                mean=tuple(map(float, data["mean"])),
                scale=tuple(map(float, data["scale"])),
                coefficients=tuple(map(float, data["coefficients"])),
                intercept=float(data["intercept"]),
                min_confidence=float(data["min_confidence"]),
                asr_engine=data["asr_engine"],
                sentiment_model=data["sentiment_model"],
                metadata=data.get("metadata", {}),
            )
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise CalibrationError(
                f"cannot read the calibrator {path} ({exc}); fit one with `voicereward calibrate`"
            ) from exc
        sizes = {len(calibrator.mean), len(calibrator.scale), len(calibrator.coefficients)}
        if sizes != {len(calibrator.signals)} or not set(calibrator.signals) <= set(ALL_SIGNALS):
            raise CalibrationError(f"calibrator {path}: signals and coefficients do not match")
        return calibrator


_default: Calibrator | None = None


def default_calibrator() -> Calibrator:
    """The committed calibrator (read once)."""
    global _default
    if _default is None:
        _default = Calibrator.load()
    return _default


def fit_logistic(
    features: np.ndarray, right: np.ndarray, l2: float = 1.0, iterations: int = 50
) -> tuple[np.ndarray, float]:
    """L2-regularised logistic regression by Newton's method (IRLS), on standardised columns.

    :param features: (n, d) standardised signals.
    :param right: (n,) 1 when the sign was right, else 0.
    :param l2: ridge penalty on the coefficients (not the intercept).
    :return: coefficients (d,) and intercept.
    """
    n, d = features.shape
    x = np.hstack([features, np.ones((n, 1))])
    weights = np.zeros(d + 1)
    penalty = np.full(d + 1, l2)
    penalty[-1] = 0.0
    for _ in range(iterations):
        p = 1.0 / (1.0 + np.exp(-np.clip(x @ weights, -50, 50)))
        gradient = x.T @ (p - right) + penalty * weights
        hessian = (x * (p * (1 - p))[:, None]).T @ x + np.diag(penalty) + 1e-9 * np.eye(d + 1)
        step = np.linalg.solve(hessian, gradient)
        weights -= step
        if np.max(np.abs(step)) < 1e-8:
            break
    return weights[:-1], float(weights[-1])


def expected_calibration_error(
    confidence: Sequence[float], right: Sequence[bool], bins: int = 10
) -> float:
    """ECE: the clip-weighted mean |accuracy - mean confidence| over equal-width bins."""
    p = np.asarray(confidence, dtype=np.float64)
    y = np.asarray(right, dtype=np.float64)
    if p.size == 0:
        return float("nan")
    index = np.minimum((p * bins).astype(int), bins - 1)
    error = 0.0
    for b in range(bins):
        chosen = index == b
        if chosen.any():
            error += chosen.sum() / p.size * abs(y[chosen].mean() - p[chosen].mean())
    return float(error)


def reliability_bins(
    confidence: Sequence[float], right: Sequence[bool], bins: int = 10
) -> list[dict[str, float]]:
    """Per equal-width bin: mean confidence, accuracy and clip count (empty bins left out)."""
    p = np.asarray(confidence, dtype=np.float64)
    y = np.asarray(right, dtype=np.float64)
    index = np.minimum((p * bins).astype(int), bins - 1)
    rows = []
    for b in range(bins):
        chosen = index == b
        if chosen.any():
            rows.append(
                {
                    "confidence": float(p[chosen].mean()),
                    "accuracy": float(y[chosen].mean()),
                    "n": int(chosen.sum()),
                }
            )
    return rows
