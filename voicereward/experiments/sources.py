"""Feedback sources: what a trainer kind needs, computed once in the parent process and
shipped to the workers.

A :class:`FeedbackSource` holds nothing for ``oracle``; the sentiment score of each phrase
text for ``text``; the full ``audio -> ASR -> sentiment`` output (``to_reward``) of every
(voice, phrase) clip for ``voice`` (:mod:`~voicereward.experiments.clips`, cached on disk),
and, for a person who corrects (issue 30), what the pipeline reads of every (voice,
correction) clip of :data:`voicereward.rl.human.CORRECTION_PHRASES` (value, intent, advice).
The pipeline is deterministic, so computing each clip once and reusing it is exactly what a
:class:`~voicereward.rl.feedback.VoiceTrainer` does inside one run. The source's fingerprint
(part of every run key) holds the pipeline's configuration and a hash of the values
themselves, so runs are reused only when they would hear exactly the same feedback.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from voicereward.errors import UserError
from voicereward.experiments.clips import clip_cache_dir, clip_values, correction_values
from voicereward.files import files_sha256
from voicereward.rl.feedback import TRAINER_KINDS, FeedbackTrainer


def _not_precomputed(*_: Any) -> None:
    raise RuntimeError("a clip was not precomputed; build the source with build_feedback_source")


@dataclass
class FeedbackSource:
    """What a trainer kind needs, precomputed once; makes each run's own trainer.

    :param kind: ``oracle``, ``text`` or ``voice``
    :param phrases: the feedback dataset as (text, label) pairs
    :param voices: the synthetic voices (``voice`` only)
    :param values: ``text``: phrase -> sentiment score; ``voice``: ``"voice\\ttext"`` ->
        the pipeline's feedback value, or None when the pipeline understood nothing
    :param fingerprint: what the values depend on (part of every run's key)
    :param flip_fraction: share of feedbacks whose sign is flipped (adversarial; 0: none)
    :param corrections: ``voice`` with corrections: ``"voice\\ttext"`` -> ``[value, intent,
        advice]`` of each correction clip; None: the trainer speaks no corrections
    """

    kind: str
    phrases: list[tuple[str, int]] = field(default_factory=list)
    voices: list[str] = field(default_factory=list)
    values: dict[str, float | None] = field(default_factory=dict)
    fingerprint: dict[str, Any] = field(default_factory=dict)
    flip_fraction: float = 0.0
    corrections: dict[str, list] | None = None

    def trainer(self, seed: int) -> FeedbackTrainer:
        """The run's trainer: the same draws as ``feedback.make_trainer(kind, seed)``, its
        signs flipped by a :class:`~voicereward.rl.feedback.SignFlipTrainer` when asked."""
        from voicereward.rl.feedback import (
            OracleTrainer,
            SignFlipTrainer,
            TextTrainer,
            VoiceTrainer,
        )

        phrases = [_Phrase(text, label) for text, label in self.phrases]
        if self.kind == "oracle":
            trainer: FeedbackTrainer = OracleTrainer()
        elif self.kind == "text":
            trainer = TextTrainer(self.values.__getitem__, phrases, seed)
        else:
            cache = {_clip(key): value for key, value in self.values.items()}
            heard = None
            if self.corrections is not None:
                heard = {_clip(key): tuple(value) for key, value in self.corrections.items()}
            trainer = VoiceTrainer(
                _not_precomputed, _not_precomputed, phrases, self.voices, seed, cache, heard
            )
        return SignFlipTrainer(trainer, self.flip_fraction, seed) if self.flip_fraction else trainer


def _clip(key: str) -> tuple[str, str]:
    voice, text = key.split("\t", 1)
    return voice, text


@dataclass(frozen=True)
class _Phrase:
    text: str
    label: int


def _pipeline_config(
    kind: str, snr_db: float | None = None, min_confidence: float | str | None = None
) -> dict[str, Any]:
    """The configuration a trainer kind's values come from (file hashes, no model loaded).

    The speech conditions appear only when set, so the clean, ungated pipeline keeps the
    cache file and run keys it had before they were options."""
    if kind != "voice" and (snr_db is not None or min_confidence is not None):
        raise UserError("--snr and --min-confidence are speech conditions: use --trainer voice")
    if isinstance(min_confidence, str) and min_confidence != "calibrated":
        raise UserError(
            f"min_confidence is a number in 0-1, 'calibrated' or None, not {min_confidence!r}"
        )
    if kind == "oracle":
        return {"trainer": "oracle", "value": 1.0}
    from voicereward.corpora import DATASET_PATH
    from voicereward.language.base import DEFAULT_MODEL, MODEL_FILES

    config = {
        "trainer": kind,
        "sentiment": DEFAULT_MODEL,
        "sentiment_head": files_sha256([MODEL_FILES[DEFAULT_MODEL]]),
        "dataset": files_sha256([DATASET_PATH]),
    }
    if kind == "text":
        return config
    if kind == "voice":
        from voicereward.speech import tts

        speech: dict[str, Any] = {} if snr_db is None else {"snr_db": snr_db}
        if min_confidence is not None:
            speech["min_confidence"] = min_confidence
        if min_confidence == "calibrated":  # a refit changes the gate: a new cache and keys
            from voicereward.reward.calibration import CALIBRATOR_PATH

            speech["calibrator"] = files_sha256([CALIBRATOR_PATH])
        return config | {
            "pipeline": "tts.synthesize -> reward.to_reward (default ASR: whisper)",
            "voices": list(tts.DEFAULT_VOICES),
            "tts": {"rate": tts.DEFAULT_RATE, "pitch": tts.DEFAULT_PITCH},
            **speech,
        }
    raise UserError(f"unknown trainer {kind!r}; use one of {', '.join(TRAINER_KINDS)}")


def build_feedback_source(
    kind: str,
    cache_dir: Path | None = None,
    on_clip: Callable[[int, int], None] | None = None,
    compute: bool = True,
    snr_db: float | None = None,
    min_confidence: float | str | None = None,
    flip_fraction: float = 0.0,
    corrections: bool = False,
) -> FeedbackSource:
    """Precompute a trainer kind's feedback values (voice: every clip, cached on disk).

    The source's fingerprint (part of every run key) is the pipeline's configuration plus a
    hash of the values themselves, so runs are reused exactly when they would hear the same
    feedback.

    :param kind: ``oracle``, ``text`` or ``voice``
    :param cache_dir: clip cache folder (default :func:`clip_cache_dir`)
    :param on_clip: progress, called with (clips done, clips in all) while computing clips
    :param compute: ``False``: use cached clips only, raise if some are missing
    :param snr_db: voice: mix white noise into every clip at this SNR (``None``: clean). Each
        clip gets its own fixed noise (seeded by voice, phrase and SNR), so a clip drawn twice
        sounds the same, as in the clean pipeline
    :param min_confidence: voice: the pipeline's confidence gate (``VoiceFeedback``'s
        ``min_confidence``): below it no feedback is given; ``"calibrated"``: the committed
        calibrator's confidence and threshold (its file hash joins the configuration)
    :param flip_fraction: flip the sign of this share of feedbacks (an adversarial trainer)
    :param corrections: voice: also speak every correction of
        :data:`voicereward.rl.human.CORRECTION_PHRASES` in every voice through the pipeline
        (with its intent reader), for a person who corrects; their outputs' hash joins the
        fingerprint (a source without them keeps the fingerprint it had)
    """
    if not 0.0 <= flip_fraction <= 1.0:
        raise UserError(f"--flip-fraction is a share in [0, 1], got {flip_fraction}")
    config = _pipeline_config(kind, snr_db, min_confidence)
    flip = {"flip_fraction": flip_fraction} if flip_fraction else {}
    if kind == "oracle":
        return FeedbackSource("oracle", fingerprint=config | flip, flip_fraction=flip_fraction)
    from voicereward.corpora import load_dataset

    phrases = [(p.text, p.label) for p in load_dataset()]
    if kind == "text":
        from voicereward.language import load_sentiment

        texts = sorted({text for text, _ in phrases})
        scores = load_sentiment().score_batch(texts)
        values = dict(zip(texts, (float(v) for v in scores), strict=True))
        voices = []
    else:
        voices = config["voices"]
        cache = cache_dir or clip_cache_dir()
        values = clip_values(phrases, config, cache, on_clip, compute)
        if all(v is None for v in values.values()):
            raise UserError(
                "the voice pipeline understood none of the clips (no feedback at all); check "
                "`voicereward reward` on a clip, or use --trainer text or oracle"
            )
    fingerprint = config | {"values": _hash(values)} | flip
    heard = None
    if corrections:
        if kind != "voice":
            raise UserError("only the voice trainer speaks corrections through the pipeline")
        heard, correction_config = correction_clips(config, cache_dir, on_clip, compute)
        fingerprint |= {"corrections": correction_config | {"values": _hash(heard)}}
    return FeedbackSource(kind, phrases, voices, values, fingerprint, flip_fraction, heard)


def _hash(values: Any) -> str:
    return hashlib.sha256(json.dumps(values, sort_keys=True).encode()).hexdigest()


def correction_clips(
    config: dict[str, Any],
    cache_dir: Path | None = None,
    on_clip: Callable[[int, int], None] | None = None,
    compute: bool = True,
) -> tuple[dict[str, list], dict[str, Any]]:
    """What the voice pipeline of ``config`` reads of every correction clip, and the
    configuration that names them (texts and intent head on top of the pipeline's)."""
    from voicereward.language.intent import INTENT_HEAD_PATH
    from voicereward.rl.human import CORRECTION_PHRASES

    texts = sorted({text for pool in CORRECTION_PHRASES.values() for text in pool})
    extra = {"correction_texts": texts, "intent_head": files_sha256([INTENT_HEAD_PATH])}
    heard = correction_values(
        texts, config | extra, cache_dir or clip_cache_dir(), on_clip, compute
    )
    return heard, extra
