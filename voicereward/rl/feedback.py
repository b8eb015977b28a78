"""Who gives the agent feedback, and when (section 4.2 of the paper).

**When: schedules.** A :class:`FeedbackSchedule` picks the training episodes in which the human
speaks. In such an episode the trainer gives one feedback, after the robot's first action,
having seen the next state (Algorithm 1: ``r_t <- r_t + f_t``):

- ``none``: no feedback (the baseline DQN);
- ``consec`` (Consec-VF): ``total`` (100) feedbacks in the first ``total`` episodes;
- ``prdc`` (Prdc-VF): ``per_period`` (10) feedbacks at the start of every ``period`` (2,000)
  episodes, at most ``total`` (100) in all.

The same schedules select *steps* for :class:`voicereward.rl.wrappers.VoiceFeedbackWrapper`
(:meth:`FeedbackSchedule.selects` answers for one index, so a loop of unknown length can ask).

**Who: trainers.** A trainer is a callable ``trainer(good) -> float | None``: a human who says
a *positive* dataset phrase when the outcome was good (in the table task: the table is
balanced) and a *negative* one otherwise; what "good" means for another task is the caller's
"was this step good?" function. ``None`` means the feedback was not understood, or the
pipeline was unsure of its sign (the calibrated confidence gate of
:class:`voicereward.reward.pipeline.VoiceFeedback`, the same gate the live page uses): the agent
then learns from the environment's reward alone, as in the paper. :meth:`feedback` gives the same
draw as a full :class:`voicereward.reward.pipeline.Feedback` record (the phrase heard, its score).
Three kinds, each labelled by what it really is (and :class:`SignFlipTrainer`, which turns
any of them adversarial):

- :class:`OracleTrainer`: exact +1 / -1, no language at all;
- :class:`TextTrainer`: the sentiment score of the phrase *text* (no speech, no ASR);
- :class:`VoiceTrainer`: the phrase spoken by a synthetic voice and passed through the whole
  audio -> ASR -> sentiment pipeline, so recognition and sentiment errors reach the agent.

Trainers take their language functions as arguments (easy to test, easy to swap); the
factories :func:`text_trainer`, :func:`voice_trainer` and :func:`make_trainer` build the
default ones from :mod:`voicereward.corpora`, :mod:`voicereward.language.base`,
:mod:`voicereward.speech.tts` and :mod:`voicereward.reward.pipeline`, imported only when called.
Scores are
memoised per phrase (text) or per (voice, phrase) clip (voice): the pipeline is deterministic,
so a clip is synthesised and recognised once, however often it is drawn.

**Seeds.** A trainer made with ``seed=s`` draws its phrases (and voices, and
:class:`SignFlipTrainer`'s flips) from ``numpy.random.default_rng(s)``, the same stream in every
run of seed ``s`` (the paper's grid builds its trainers so, and never reseeds them). Every
trainer here has ``reseed(s)``, which restarts its draws as if it had just been made with
``seed=s`` (memoised scores and clips are kept: they do not depend on the seed);
:class:`voicereward.rl.wrappers.VoiceFeedbackWrapper` calls it on ``reset(seed=s)``, so a
wrapped environment's feedback, like its dynamics, follows from the seed.
"""

from __future__ import annotations

from collections.abc import Callable, MutableMapping, Sequence
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

from voicereward.errors import UserError
from voicereward.reward.pipeline import Feedback

FEEDBACK_KINDS = ("none", "consec", "prdc")
TRAINER_KINDS = ("oracle", "text", "voice")


@dataclass(frozen=True)
class FeedbackSchedule:
    """Which episodes (or, for a wrapper, which steps) get one feedback each.

    :param kind: ``"none"``, ``"consec"`` or ``"prdc"``
    :param total: feedbacks in a whole run (Table 3: 100)
    :param period: ``prdc`` only: episodes from one burst of feedback to the next
    :param per_period: ``prdc`` only: feedbacks in each burst, in consecutive episodes
    """

    kind: str = "none"
    total: int = 100
    period: int = 2000
    per_period: int = 10

    def __post_init__(self) -> None:
        if self.kind not in FEEDBACK_KINDS:
            raise UserError(f"unknown feedback schedule {self.kind!r}; use one of {FEEDBACK_KINDS}")
        if self.total < 0 or self.period < 1 or not 0 <= self.per_period <= self.period:
            raise UserError(
                "feedback schedule needs total >= 0, period >= 1 and 0 <= per_period <= period"
            )

    def episodes(self, n_episodes: int) -> np.ndarray:
        """Sorted 0-based indices of the episodes with feedback, among ``n_episodes``."""
        if self.kind == "none":
            chosen = np.empty(0, dtype=np.int64)
        elif self.kind == "consec":
            chosen = np.arange(min(self.total, n_episodes))
        else:
            starts = np.arange(0, n_episodes, self.period)
            chosen = (starts[:, None] + np.arange(self.per_period)[None, :]).ravel()
            chosen = chosen[chosen < n_episodes][: self.total]
        return chosen.astype(np.int64)

    def selects(self, index: int) -> bool:
        """Whether episode (or step) ``index`` (0-based) gets feedback; the same choice as
        :meth:`episodes`, without knowing how many there will be."""
        if self.kind == "none" or index < 0:
            return False
        if self.kind == "consec":
            return index < self.total
        burst, offset = divmod(index, self.period)
        return offset < self.per_period and burst * self.per_period + offset < self.total

    def mask(self, n_episodes: int) -> np.ndarray:
        """Boolean array, True for each episode with feedback."""
        mask = np.zeros(n_episodes, dtype=bool)
        mask[self.episodes(n_episodes)] = True
        return mask


class FeedbackTrainer(Protocol):
    """A (simulated) human: turns the outcome the human saw into a feedback value or None."""

    label: str

    def __call__(self, good: bool) -> float | None: ...


class RecordingTrainer(FeedbackTrainer, Protocol):
    """A trainer that can also say what it said: the draw as a :class:`Feedback` record."""

    def feedback(self, good: bool) -> Feedback: ...


def record_of(
    value: float | None,
    transcript: str,
    score: float | None,
    asr_engine: str,
    sentiment_model: str,
    reason: str | None = None,
) -> Feedback:
    """A :class:`Feedback` record made without the audio pipeline: a simulated trainer's
    value, or no feedback at all (no time measured)."""
    if value is None and reason is None:
        reason = "not understood"
    return Feedback(
        transcript=transcript,
        score=score,
        reward=value,
        confidence=None,
        reason=reason,
        asr_engine=asr_engine,
        sentiment_model=sentiment_model,
        asr_seconds=0.0,
        sentiment_seconds=0.0,
        seconds=0.0,
    )


HeardCorrection = tuple[float | None, str | None, str | None]
"""What a spoken correction gives the learner: ``(value, intent, advice)``."""


def heard_correction(feedback: Feedback) -> HeardCorrection:
    """What reaches a learner of one spoken correction: its value, intent and advice as the
    pipeline read them, or ``(None, None, None)`` where the gate gave no feedback (a learner
    takes advice only from feedback that passed the gate: :attr:`Feedback.intent`)."""
    if feedback.reward is None:
        return (None, None, None)
    return (float(feedback.reward), feedback.intent, feedback.advice)


class PhraseLike(Protocol):
    """What a trainer needs of a dataset phrase (:class:`voicereward.corpora.Phrase`)."""

    text: str
    label: int


def _split_by_label(phrases: Sequence[PhraseLike]) -> tuple[list[str], list[str]]:
    positive = [p.text for p in phrases if p.label > 0]
    negative = [p.text for p in phrases if p.label < 0]
    if not positive or not negative:
        raise UserError("a feedback trainer needs both positive and negative phrases")
    return positive, negative


class OracleTrainer:
    """Exact feedback: ``+value`` when the target was reached, ``-value`` otherwise.

    :param value: magnitude of the feedback
    """

    label = "oracle: exact +/-1, no speech and no sentiment analysis"

    def __init__(self, value: float = 1.0) -> None:
        self.value = value

    def __call__(self, good: bool) -> float:
        return self.value if good else -self.value

    def reseed(self, seed: int) -> None:
        """Nothing to reseed: the oracle draws nothing."""

    def feedback(self, good: bool) -> Feedback:
        """The value as a record: no words, score +1 or -1."""
        return record_of(self(good), "", 1.0 if good else -1.0, "none", "oracle")


class TextTrainer:
    """Feedback = sentiment of a random positive/negative phrase's text.

    :param score_text: text -> score in [-1, 1]
    :param phrases: the feedback dataset (needs both labels)
    :param seed: seeds the trainer's own choice of phrases
    :param sentiment_model: the name :meth:`feedback` records for ``score_text``
    """

    label = "text: sentiment of the phrase text (no speech, no ASR)"

    def __init__(
        self,
        score_text: Callable[[str], float],
        phrases: Sequence[PhraseLike],
        seed: int = 0,
        sentiment_model: str = "text",
    ) -> None:
        self.score_text = score_text
        self.sentiment_model = sentiment_model
        self.positive, self.negative = _split_by_label(phrases)
        self.rng = np.random.default_rng(seed)
        self.scores: dict[str, float] = {}

    def reseed(self, seed: int) -> None:
        """Draw from now on as a trainer made with ``seed`` would (the scores stay memoised)."""
        self.rng = np.random.default_rng(seed)

    def score(self, text: str) -> float:
        """The (memoised) sentiment score of a phrase."""
        if text not in self.scores:
            self.scores[text] = float(self.score_text(text))
        return self.scores[text]

    def __call__(self, good: bool) -> float:
        return self.feedback(good).reward

    def feedback(self, good: bool) -> Feedback:
        """A random phrase of the right polarity; its text stands in for the transcript."""
        pool = self.positive if good else self.negative
        text = pool[self.rng.integers(len(pool))]
        score = self.score(text)
        return record_of(score, text, score, "none (text trainer)", self.sentiment_model)


class VoiceTrainer:
    """Feedback = a random phrase spoken by a random voice, through the audio pipeline.

    :param speak: ``(text, voice) -> audio`` (16 kHz float samples)
    :param to_reward: ``audio -> value in [-1, 1]``, or None when not understood; or
        ``audio -> Feedback`` (a :class:`voicereward.reward.pipeline.VoiceFeedback`), whose records
        :meth:`feedback` then returns
    :param phrases: the feedback dataset (needs both labels)
    :param voices: voice names ``speak`` accepts
    :param seed: seeds the trainer's own choice of phrases and voices
    :param cache: ``(voice, text) -> value`` memo; pass one shared mapping to reuse clips
        across trainers (the pipeline is deterministic)
    :param corrections: ``(voice, text) -> (value, intent, advice)`` memo of the corrections
        this trainer speaks (:meth:`correction`); None: it speaks none (a
        :class:`~voicereward.rl.human.SimulatedHuman` that corrects refuses it). Missing
        clips are computed by ``to_reward``, which must then return the pipeline's
        :class:`~voicereward.reward.pipeline.Feedback` (its intent and advice)
    """

    label = "voice: synthesized speech -> ASR -> sentiment (the full to_reward pipeline)"

    def __init__(
        self,
        speak: Callable[[str, str], np.ndarray],
        to_reward: Callable[[np.ndarray], float | None],
        phrases: Sequence[PhraseLike],
        voices: Sequence[str],
        seed: int = 0,
        cache: MutableMapping[tuple[str, str], float | None] | None = None,
        corrections: MutableMapping[tuple[str, str], HeardCorrection] | None = None,
    ) -> None:
        if not voices:
            raise UserError("the voice trainer needs at least one voice")
        self.corrections = corrections
        self.speak = speak
        self.to_reward = to_reward
        self.positive, self.negative = _split_by_label(phrases)
        self.voices = list(voices)
        self.rng = np.random.default_rng(seed)
        self.cache = {} if cache is None else cache
        self.records: dict[tuple[str, str], Feedback] = {}

    def reseed(self, seed: int) -> None:
        """Draw from now on as a trainer made with ``seed`` would (the clips stay memoised)."""
        self.rng = np.random.default_rng(seed)

    def clip_value(self, voice: str, text: str) -> float | None:
        """The pipeline's output for one (voice, phrase) clip, computed once."""
        key = (voice, text)
        if key not in self.cache:
            result = self.to_reward(self.speak(text, voice))
            if isinstance(result, Feedback):
                self.records[key] = result
                result = result.reward
            self.cache[key] = None if result is None else float(result)
        return self.cache[key]

    def clip_feedback(self, voice: str, text: str) -> Feedback:
        """The record of one clip: the pipeline's own, or (for a value that came from the
        cache, or from a ``to_reward`` that returns only values) one holding just the value."""
        value = self.clip_value(voice, text)
        if (voice, text) in self.records:
            return self.records[voice, text]
        return record_of(value, "", value, f"voice {voice!r}", "pipeline (value only)")

    def precompute(self) -> None:
        """Run every (voice, phrase) clip through the pipeline now, e.g. before timing."""
        for voice in self.voices:
            for text in self.positive + self.negative:
                self.clip_value(voice, text)

    def _draw(self, good: bool) -> tuple[str, str]:
        pool = self.positive if good else self.negative
        text = pool[self.rng.integers(len(pool))]
        return self.voices[self.rng.integers(len(self.voices))], text

    def __call__(self, good: bool) -> float | None:
        return self.clip_value(*self._draw(good))

    @property
    def speaks_corrections(self) -> bool:
        """Whether :meth:`correction` can be asked (a correction memo was given)."""
        return self.corrections is not None

    def correction(self, intent: str, advice: str | None, text: str) -> HeardCorrection:
        """Speak a correction's words in a drawn voice through the pipeline: what it read,
        ``(value, intent, advice)`` (:func:`heard_correction`). The meant ``intent`` and
        ``advice`` are not passed on: the learner gets only what the pipeline heard."""
        if self.corrections is None:
            raise UserError("this voice trainer was made without corrections; pass corrections={}")
        voice = self.voices[self.rng.integers(len(self.voices))]
        key = (voice, text)
        if key not in self.corrections:
            result = self.to_reward(self.speak(text, voice))
            if not isinstance(result, Feedback):
                raise UserError(
                    "a spoken correction needs the pipeline's Feedback record (its intent and "
                    "advice), not a value: give the voice trainer a VoiceFeedback as to_reward"
                )
            self.corrections[key] = heard_correction(result)
        return self.corrections[key]

    def feedback(self, good: bool) -> Feedback:
        """The same draw as a call, as the pipeline's record (transcript, score, confidence)."""
        return self.clip_feedback(*self._draw(good))


class SignFlipTrainer:
    """An adversarial trainer: another trainer whose feedback changes sign on a share of calls.

    Each feedback is flipped with probability ``fraction``, drawn from the trainer's own
    generator (so a run's flips are fixed by its seed); ``None`` (not understood) stays None.

    :param trainer: the trainer whose feedback is flipped (e.g. :class:`OracleTrainer`)
    :param fraction: probability that a feedback's sign is flipped, in [0, 1]
    :param seed: seeds the flips
    """

    def __init__(self, trainer: FeedbackTrainer, fraction: float, seed: int = 0) -> None:
        if not 0.0 <= fraction <= 1.0:
            raise UserError(f"the flipped share of feedback is in [0, 1], got {fraction}")
        self.trainer, self.fraction = trainer, fraction
        self.rng = np.random.default_rng([seed, 2])  # apart from the run's other streams
        self.label = f"{trainer.label}; sign flipped on {fraction:.0%} of feedbacks (adversarial)"

    def __call__(self, target_reached: bool) -> float | None:
        value = self.trainer(target_reached)
        flip = self.rng.random() < self.fraction  # drawn every call: flips fixed by the seed
        return None if value is None else (-value if flip else value)

    def feedback(self, target_reached: bool) -> Feedback:
        """The same draws as a call, as a record: the wrapped trainer's (its own record, or one
        holding just its value), its ``reward`` negated when flipped (the transcript and
        score stay what was said and heard)."""
        inner = getattr(self.trainer, "feedback", None)
        if inner is None:
            value = self.trainer(target_reached)
            record = record_of(value, "", value, "none", "value only")
        else:
            record = inner(target_reached)
        flip = self.rng.random() < self.fraction
        if record.reward is None or not flip:
            return record
        return replace(record, reward=-record.reward)

    def reseed(self, seed: int) -> None:
        """Flip (and let the wrapped trainer draw) as ``SignFlipTrainer(trainer made with seed,
        fraction, seed)`` would: how the grid builds a run's adversarial trainer."""
        inner = getattr(self.trainer, "reseed", None)
        if inner is not None:
            inner(seed)
        self.rng = np.random.default_rng([seed, 2])


# --- default trainers, built from the project's own modules on demand ------------------------


def text_trainer(seed: int = 0, sentiment: str | None = None) -> TextTrainer:
    """A :class:`TextTrainer` on the feedback dataset with the default sentiment model."""
    from voicereward.corpora import load_dataset
    from voicereward.language import load_sentiment

    model = load_sentiment(sentiment)
    return TextTrainer(model.score, load_dataset(), seed, model.name)


def voice_trainer(
    seed: int = 0,
    voices: Sequence[str] | None = None,
    cache: MutableMapping[tuple[str, str], float | None] | None = None,
    corrections: MutableMapping[tuple[str, str], HeardCorrection] | None = None,
) -> VoiceTrainer:
    """A :class:`VoiceTrainer`: dataset phrases, the default synthetic voices, and the
    default :class:`voicereward.reward.pipeline.VoiceFeedback` (loaded on the first clip),
    which reads intents, so it speaks corrections too (memoised in ``corrections``)."""
    from voicereward.corpora import load_dataset
    from voicereward.reward import pipeline as reward
    from voicereward.speech import tts
    from voicereward.speech.audio import SAMPLE_RATE

    def listen(audio: np.ndarray) -> Feedback:
        return reward.shared_feedback()(audio, SAMPLE_RATE)  # tts speaks at 16 kHz

    return VoiceTrainer(
        tts.synthesize,
        listen,
        load_dataset(),
        list(voices or tts.DEFAULT_VOICES),
        seed,
        cache,
        {} if corrections is None else corrections,
    )


def make_trainer(kind: str, seed: int = 0) -> RecordingTrainer:
    """The default trainer of a kind: ``"oracle"``, ``"text"`` or ``"voice"``."""
    if kind == "oracle":
        return OracleTrainer()
    if kind == "text":
        return text_trainer(seed)
    if kind == "voice":
        return voice_trainer(seed)
    raise UserError(f"unknown trainer {kind!r}; use one of {TRAINER_KINDS}")
