"""What every speech recogniser shares: the :class:`Transcript` result and the engine base.

An engine turns anything :func:`voicereward.speech.audio.load_audio` accepts into a
:class:`Transcript`. The base class loads and validates the audio, runs the speech detector
first (so that silence, tones and noise give ``text == ""`` with ``reason`` set instead of an
invented phrase) and times the call; subclasses only implement :meth:`ASREngine._recognise`.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from voicereward.errors import UserError
from voicereward.speech.audio import AudioSource, load_audio
from voicereward.speech.vad import DEFAULT_DETECTOR, SpeechDetector

NO_SPEECH = "no speech detected"
"""``Transcript.reason`` when the speech detector (or the recogniser) finds no speech."""

NOT_RECOGNISED = "nothing recognised"
"""``Transcript.reason`` when there was speech but the recogniser produced no words."""

OUT_OF_GRAMMAR = "out of grammar"
"""``Transcript.reason`` when a grammar-constrained engine rejects what it heard."""


class ASRError(UserError):
    """An ASR engine cannot be used as asked (unknown name, missing model, bad option)."""


DATASET_VOCABULARY = "dataset"
"""``vocabulary=`` value that stands for the 100 phrases of the feedback dataset."""


def resolve_vocabulary(vocabulary: Sequence[str] | str | None) -> list[str]:
    """The phrase list for a ``vocabulary`` option: a list, ``"dataset"``, or ``None``."""
    if vocabulary is None:
        return []
    if isinstance(vocabulary, str):
        if vocabulary != DATASET_VOCABULARY:
            raise ASRError(
                f"vocabulary must be a list of phrases, None or {DATASET_VOCABULARY!r}, "
                f"not {vocabulary!r}"
            )
        from voicereward.corpora import load_dataset

        return [phrase.text for phrase in load_dataset()]
    return [phrase for phrase in vocabulary if phrase.strip()]


@dataclass(frozen=True)
class Transcript:
    """What an engine heard in one clip.

    :param text: the words recognised; ``""`` means nothing was recognised.
    :param confidence: the engine's confidence in ``text`` in [0, 1], or ``None`` if it has
        no such score (or nothing was recognised).
    :param engine: the engine's name, e.g. ``"whisper:base"``.
    :param seconds: wall-clock processing time for this clip (loading and detection included).
    :param reason: why ``text`` is empty (:data:`NO_SPEECH`, :data:`NOT_RECOGNISED`,
        :data:`OUT_OF_GRAMMAR`); ``None`` when there is text.
    :param avg_logprob: the decoder's mean log-probability per token of ``text``, for engines
        that have one (Whisper).
    :param no_speech_prob: the decoder's probability that the clip holds no speech (Whisper).
    :param alternatives: the next-best distinct hypotheses, best first (Whisper's n-best list),
        so that a caller can tell whether they mean the same thing as ``text``.
    """

    text: str
    confidence: float | None
    engine: str
    seconds: float
    reason: str | None = None
    avg_logprob: float | None = None
    no_speech_prob: float | None = None
    alternatives: tuple[str, ...] = ()


@dataclass(frozen=True)
class Recognition:
    """What a subclass's recogniser returns for one clip (the base class adds the rest)."""

    text: str
    confidence: float | None = None
    reason: str | None = None
    avg_logprob: float | None = None
    no_speech_prob: float | None = None
    alternatives: tuple[str, ...] = ()


class ASREngine(ABC):
    """A loaded speech recogniser; safe to call from several threads.

    :param detector: the speech detector run before recognition; ``None`` turns it off.
    :param max_seconds: longest clip accepted (longer raises :class:`AudioError`).
    """

    name: str = "asr"

    def __init__(
        self, *, detector: SpeechDetector | None = DEFAULT_DETECTOR, max_seconds: float = 30.0
    ) -> None:
        self.detector = detector
        self.max_seconds = max_seconds

    def transcribe(self, audio: AudioSource, sample_rate: int | None = None) -> Transcript:
        """Recognise one clip (a path, file bytes, or an array with ``sample_rate``)."""
        start = time.perf_counter()
        samples = load_audio(audio, sample_rate, max_seconds=self.max_seconds)
        if self.detector is not None and not self.detector.has_speech(samples):
            recognition = Recognition("", None, NO_SPEECH)
        else:
            recognition = self._recognise(samples)
            if not recognition.text and recognition.reason is None:
                recognition = Recognition("", None, NOT_RECOGNISED)
        return Transcript(
            text=recognition.text,
            confidence=recognition.confidence,
            engine=self.name,
            seconds=time.perf_counter() - start,
            reason=recognition.reason,
            avg_logprob=recognition.avg_logprob,
            no_speech_prob=recognition.no_speech_prob,
            alternatives=recognition.alternatives,
        )

    def transcribe_batch(
        self, audios: Iterable[AudioSource], sample_rate: int | None = None
    ) -> list[Transcript]:
        """Recognise several clips, in order."""
        return [self.transcribe(audio, sample_rate) for audio in audios]

    @abstractmethod
    def _recognise(self, samples: np.ndarray) -> Recognition:
        """Recognise validated 16 kHz mono float32 speech."""
