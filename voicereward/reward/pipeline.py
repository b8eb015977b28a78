"""From voice to reward: audio -> ASR -> sentiment -> a feedback value, or no feedback.

This is the paper's "voice feedback recognition and conversion module" (section 3.2): the
trainer's speech is transcribed, the transcript's sentiment in [-1, 1] becomes the feedback
f_t, and the RL loop adds it to the environment reward (``r_t <- r_t + f_t``). "If ASR could
not correctly recognize speech signal, this module takes feedback as 'none'": here that is
``None``, with the reason recorded. It also abstains when it is unsure: the calibrated
confidence (:mod:`voicereward.reward.calibration`, the estimated probability that the feedback's
sign is right) must reach ``min_confidence``, because for an RL learner a wrong-sign reward is the
harmful failure while no feedback only costs the trainer a repeat.

Two ways in:

- :func:`to_reward` ``(audio) -> float | None``: one call for any RL loop; the models load on
  the first call and are reused.
- :class:`VoiceFeedback`: a reusable, thread-safe object whose call returns a full
  :class:`Feedback` record (transcript, score, reward, confidence, engines, timings).

Per-utterance problems (invalid audio, no speech, an engine failing on one clip) never raise
into the RL loop unless ``strict=True``: they give ``reward=None`` and are logged with the
reason. Setup problems (a model that is not installed) raise when the models are loaded,
because a loop that silently never gets feedback is worse than one that stops.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any, Protocol

from voicereward.errors import UserError
from voicereward.reward.calibration import (
    PHRASES_CALIBRATOR_PATH,
    Calibrator,
    default_calibrator,
    measure_signals,
)
from voicereward.speech.audio import SAMPLE_RATE, AudioError, load_audio

log = logging.getLogger(__name__)


class _Transcriber(Protocol):
    name: str

    def transcribe(self, audio: Any, sample_rate: int | None = None) -> Any: ...

    def transcribe_batch(
        self, audios: Sequence[Any], sample_rate: int | None = None
    ) -> list[Any]: ...


class _Scorer(Protocol):
    name: str

    def score_batch(self, texts: list[str]) -> list[float]: ...


@dataclass(frozen=True)
class Feedback:
    """What :class:`VoiceFeedback` made of one utterance.

    Attributes:
        transcript: the recognised text, ``""`` when nothing was recognised.
        score: the transcript's sentiment in [-1, 1]; ``None`` when there was no transcript.
        reward: the feedback value for the RL loop (``scale * score``), or ``None`` for
            "no feedback" (then ``reason`` says why).
        confidence: the calibrated probability that the sign of ``score`` is right, when a
            calibrator fitted for this engine and sentiment model applies; else ``None``.
        reason: why ``reward`` is ``None``; ``None`` when there is a reward. An abstention
            for low confidence names the weakest signal.
        asr_engine, sentiment_model: names of the components that produced it.
        asr_seconds, sentiment_seconds, seconds: time spent in each step and in total (for
            a batch, the batch's time divided by the number of utterances).
        asr_confidence: the engine's own score in [0, 1] (Whisper: exp of the mean token
            log-probability), when it reports one.
        signals: the calibrator's inputs (:func:`voicereward.reward.calibration.measure_signals`;
            ``phrase_distance`` only for a calibrator that uses it), for engines that report
            token log-probabilities.
        intent: what the transcript asks of the robot (:data:`voicereward.language.intent.INTENTS`:
            praise, criticism, correction, hold, none), read by the default sentiment model's
            intent head; ``None`` when there is no transcript or no intent reader. Reported
            also when ``reward`` is ``None`` (what was heard), but a learner should take
            ``advice`` only from feedback that passed the gate.
        advice: for a ``correction``, its direction
            (:data:`voicereward.language.intent.DIRECTIONS`: raise, lower, other_way, more,
            less); else ``None`` (``hold`` is advice by itself: keep still). In the task's own
            terms: :func:`voicereward.rl.advice.advised_actions` ``(intent, advice, last)``.
        intent_confidence: the intent head's probability for ``intent`` (and ``advice``);
            not calibrated on speech.
    """

    transcript: str
    score: float | None
    reward: float | None
    confidence: float | None
    reason: str | None
    asr_engine: str
    sentiment_model: str
    asr_seconds: float
    sentiment_seconds: float
    seconds: float
    asr_confidence: float | None = None
    signals: dict[str, float] | None = None
    intent: str | None = None
    advice: str | None = None
    intent_confidence: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict of the record."""
        return asdict(self)


class VoiceFeedback:
    """Turns utterances into feedback values with models loaded once.

    Args:
        asr: an engine name for :func:`voicereward.speech.asr.load_engine` (``"whisper"``, the
            default; ``"vosk"``; ``"pocketsphinx"``) or an engine object.
        sentiment: a model name for :func:`voicereward.language.load_sentiment` (``None``:
            the embedded student model; ``"minilm"``, ``"llm"``, ``"vader"``; a Hugging Face
            checkpoint path or id) or a model object.
        scale: multiplies the sentiment score; the paper adds the raw score (``scale=1``).
        min_confidence: give no feedback when the calibrated confidence is below this. The
            default, ``"calibrated"``, is the calibrator's threshold chosen on validation
            voices (a trade-off: it abstains on some right answers to avoid most wrong
            ones; figures in the README); ``None`` always answers. Where no calibrator
            applies (another engine or sentiment model), a number gates the engine's own
            confidence and ``"calibrated"`` turns the gate off.
        calibrator: ``"default"`` (the committed :mod:`voicereward.reward.calibration` model,
            fitted on natural trainer speech), ``"phrases"`` (the gate fitted on the 100
            dataset phrases: more of them answered, too many wrong signs elsewhere), a
            path to a calibrator JSON file, a :class:`~voicereward.reward.calibration.Calibrator`,
            or ``None`` (no calibrated confidence).
        min_magnitude: when > 0, scores with ``|score| < min_magnitude`` give no feedback
            (treat neutral, non-evaluative speech as no feedback).
        strict: raise per-utterance errors instead of returning ``reward=None``.
        max_seconds: longer audio is rejected as invalid.
        intents: read each transcript's intent and advice (:attr:`Feedback.intent`) from the
            same encoder pass as its score. ``None`` (default): when the sentiment model is
            the default student and its intent head loads; ``True``: required (raises if it
            cannot be read); ``False``: off. The reward does not depend on it.
        asr_options, sentiment_options: passed to the loaders when names are given.

    Calling the object is thread-safe: the engines and models are, and it keeps no
    per-call state.
    """

    def __init__(
        self,
        asr: str | _Transcriber = "whisper",
        sentiment: str | _Scorer | None = None,
        *,
        scale: float = 1.0,
        min_confidence: float | str | None = "calibrated",
        calibrator: Any = "default",
        min_magnitude: float = 0.0,
        strict: bool = False,
        max_seconds: float = 30.0,
        intents: bool | None = None,
        asr_options: dict[str, Any] | None = None,
        sentiment_options: dict[str, Any] | None = None,
    ) -> None:
        if isinstance(asr, str):
            from voicereward.speech.asr import load_engine

            asr = load_engine(asr, **(asr_options or {}))
        if sentiment is None or isinstance(sentiment, str):
            from voicereward.language import load_sentiment

            sentiment = load_sentiment(sentiment, **(sentiment_options or {}))
        self.asr = asr
        self.sentiment = sentiment
        self.scale = scale
        self.calibrator = _resolve_calibrator(calibrator)
        self.calibrated = self.calibrator is not None and self.calibrator.applies_to(
            asr.name, sentiment.name
        )
        if min_confidence == "calibrated":
            min_confidence = self.calibrator.min_confidence if self.calibrated else None
            if not self.calibrated and self.calibrator is not None:
                log.info(
                    "no calibrated confidence gate: the calibrator was fitted for %s + %s, "
                    "not %s + %s (refit with `voicereward calibrate`)",
                    self.calibrator.asr_engine,
                    self.calibrator.sentiment_model,
                    asr.name,
                    sentiment.name,
                )
        elif isinstance(min_confidence, str):
            raise UserError(
                f"min_confidence must be a number, None or 'calibrated', not {min_confidence!r}"
            )
        self.min_confidence = min_confidence
        self._snapper = None
        self._snapper_lock = threading.Lock()
        self._uses_distance = self.calibrated and self.calibrator.uses("phrase_distance")
        self.min_magnitude = min_magnitude
        self.strict = strict
        self.max_seconds = max_seconds
        self.intent_reader = _intent_reader(sentiment, intents)

    def __call__(self, audio: Any, sample_rate: int | None = None) -> Feedback:
        """Feedback for one utterance (a path, file bytes, or an array with ``sample_rate``)."""
        return self.batch([audio], sample_rate=sample_rate)[0]

    def reward(self, audio: Any, sample_rate: int | None = None) -> float | None:
        """Just the feedback value of one utterance (``None``: no feedback)."""
        return self(audio, sample_rate).reward

    def batch(self, audios: Sequence[Any], sample_rate: int | None = None) -> list[Feedback]:
        """Feedback for several utterances, transcribed and scored in batches.

        ``sample_rate`` applies to array inputs; files carry their own.
        """
        start = time.perf_counter()
        results: list[Feedback | None] = [None] * len(audios)
        valid: list[int] = []
        samples: list[Any] = []
        for i, audio in enumerate(audios):  # preprocess: validate and resample
            try:
                samples.append(load_audio(audio, sample_rate, max_seconds=self.max_seconds))
                valid.append(i)
            except AudioError as exc:
                results[i] = self._no_feedback(f"invalid audio: {exc}", start, exc)

        transcripts = self._transcribe(samples, valid, results, start)
        asr_done = time.perf_counter()
        asr_seconds = (asr_done - start) / max(len(valid), 1)

        heard = [t for t in transcripts.values() if t.text]
        # the transcript and its n-best alternatives, scored in one pass
        texts = [text for t in heard for text in (t.text, *t.alternatives)]
        scored, read = self._score(texts)
        scores, intents = iter(scored), iter(read)
        # the phoneme distance needs espeak-ng's phonemiser: only for a calibrator using it
        with_signals = [t.text for t in heard if t.avg_logprob is not None]
        distances = self._phrase_distances(with_signals) if self._uses_distance else None
        sentiment_seconds = (time.perf_counter() - asr_done) / max(len(heard), 1)
        clip_of = dict(zip(valid, samples, strict=True))
        for i, transcript in transcripts.items():  # postprocess: signals, gate and scale
            score, signals, intent = None, None, None
            if transcript.text:
                score, intent = next(scores), next(intents)
                alternative_scores = [next(scores) for _ in transcript.alternatives]
                for _ in transcript.alternatives:
                    next(intents)
                if transcript.avg_logprob is not None:
                    signals = measure_signals(
                        clip_of[i],
                        transcript,
                        score,
                        alternative_scores,
                        next(distances) if distances is not None else None,
                    )
            results[i] = self._decide(
                transcript, score, signals, intent, asr_seconds, sentiment_seconds
            )
        return [r for r in results if r is not None]

    # -- steps -----------------------------------------------------------------------------

    def _transcribe(self, samples, valid, results, start) -> dict[int, Any]:
        if not samples:
            return {}
        try:
            return dict(zip(valid, self.asr.transcribe_batch(samples, SAMPLE_RATE), strict=True))
        except Exception as exc:  # an engine failure on a batch: retry one by one
            if self.strict:
                raise
            log.warning("ASR batch failed (%s); transcribing one by one", exc)
        transcripts = {}
        for i, audio in zip(valid, samples, strict=True):
            try:
                transcripts[i] = self.asr.transcribe(audio, SAMPLE_RATE)
            except Exception as exc:
                results[i] = self._no_feedback(f"ASR failed: {exc}", start, exc)
        return transcripts

    def _score(self, texts: list[str]) -> tuple[list[float], list[Any]]:
        """Scores in [-1, 1] and, with an intent reader, intents (else ``None`` each)."""
        if not texts:
            return [], []
        if self.intent_reader is not None:  # one encoder pass for both
            scores, intents = self.intent_reader.score_and_read(texts)
        else:
            scores, intents = self.sentiment.score_batch(texts), [None] * len(texts)
        return [max(-1.0, min(1.0, float(s))) for s in scores], intents

    def _phrase_distances(self, texts: list[str]):
        """Phoneme distance of each text to the nearest dataset phrase (one espeak-ng load)."""
        if not texts:
            return iter(())
        with self._snapper_lock:
            if self._snapper is None:
                from voicereward.corpora import load_dataset
                from voicereward.speech.asr.snap import PhraseSnapper

                self._snapper = PhraseSnapper([p.text for p in load_dataset()], 1.0)
        self._snapper.sounds(texts)  # converts the new ones in one call
        return iter([self._snapper.nearest(text)[1] for text in texts])

    def _decide(
        self, transcript, score, signals, intent, asr_seconds, sentiment_seconds
    ) -> Feedback:
        reason = None
        asr_confidence = transcript.confidence
        confidence = None
        if signals is not None and self.calibrated:
            confidence = self.calibrator.probability(signals)
        if not transcript.text:
            reason = transcript.reason or "nothing recognised"
        elif self.min_confidence is not None and confidence is not None:
            if confidence < self.min_confidence:
                reason = (
                    f"confidence {confidence:.2f} below {self.min_confidence:.2f}; weakest "
                    f"signal: {self.calibrator.weakest_signal(signals)}"
                )
        elif (
            self.min_confidence is not None
            and not self.calibrated
            and asr_confidence is not None
            and asr_confidence < self.min_confidence
        ):
            # no calibrator for this engine and sentiment model: the engine's own score
            reason = f"ASR confidence {asr_confidence:.2f} below {self.min_confidence:.2f}"
        if reason is None and transcript.text and abs(score) < self.min_magnitude:
            reason = f"neutral: |score| {abs(score):.2f} below {self.min_magnitude:.2f}"
        if reason is not None:
            log.info("no feedback: %s (transcript %r)", reason, transcript.text)
        return Feedback(
            transcript=transcript.text,
            score=score,
            reward=None if reason is not None else self.scale * score,
            confidence=confidence,
            reason=reason,
            asr_engine=self.asr.name,
            sentiment_model=self.sentiment.name,
            asr_seconds=asr_seconds,
            sentiment_seconds=sentiment_seconds if transcript.text else 0.0,
            seconds=asr_seconds + (sentiment_seconds if transcript.text else 0.0),
            asr_confidence=asr_confidence,
            signals=signals,
            intent=None if intent is None else intent.intent,
            advice=None if intent is None else intent.advice,
            intent_confidence=None if intent is None else intent.confidence,
        )

    def _no_feedback(self, reason: str, start: float, exc: Exception) -> Feedback:
        if self.strict:
            raise exc
        log.warning("no feedback: %s", reason)
        return Feedback(
            transcript="",
            score=None,
            reward=None,
            confidence=None,
            reason=reason,
            asr_engine=self.asr.name,
            sentiment_model=self.sentiment.name,
            asr_seconds=0.0,
            sentiment_seconds=0.0,
            seconds=time.perf_counter() - start,
        )


def _intent_reader(sentiment: Any, wanted: bool | None) -> Any:
    """The intent reader sharing the student's encoder, or ``None`` (see ``intents``)."""
    from voicereward.language.base import STUDENT_MODEL
    from voicereward.language.intent import IntentModelError, IntentReader

    if wanted is False:
        return None
    if getattr(sentiment, "name", None) != STUDENT_MODEL:
        if wanted:
            raise UserError(
                f"intents are read by the default sentiment model's head, not by "
                f"{getattr(sentiment, 'name', sentiment)!r}; use the default model or intents=False"
            )
        return None
    try:
        return IntentReader(sentiment)
    except IntentModelError as exc:
        if wanted:
            raise
        log.warning("no intents: %s", exc)
        return None


def _resolve_calibrator(calibrator: Any) -> Calibrator | None:
    if calibrator is None or isinstance(calibrator, Calibrator):
        return calibrator
    if isinstance(calibrator, str) and calibrator == "default":
        return default_calibrator()
    if isinstance(calibrator, str) and calibrator == "phrases":
        return Calibrator.load(PHRASES_CALIBRATOR_PATH)
    return Calibrator.load(calibrator)


_shared: dict[tuple, VoiceFeedback] = {}
_shared_lock = threading.Lock()


def shared_feedback(**options: Any) -> VoiceFeedback:
    """The process-wide :class:`VoiceFeedback` for these options (built on first use)."""
    key = tuple(sorted((k, repr(v)) for k, v in options.items()))
    with _shared_lock:
        if key not in _shared:
            _shared[key] = VoiceFeedback(**options)
        return _shared[key]


def to_reward(audio: Any, sample_rate: int | None = None, **options: Any) -> float | None:
    """The feedback value of one utterance, or ``None`` for no feedback.

    ``audio`` is a file path, the bytes of an audio file, or a numpy array (then give
    ``sample_rate``). ``options`` are :class:`VoiceFeedback`'s; the models for each set of
    options load once per process. Per-utterance problems give ``None`` (logged with the
    reason) unless ``strict=True``; so does an utterance whose calibrated confidence is below
    the default ``min_confidence`` (``min_confidence=None`` always answers).

    >>> to_reward("well_done.wav")  # doctest: +SKIP
    0.93
    """
    return shared_feedback(**options).reward(audio, sample_rate)
