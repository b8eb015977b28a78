"""Simulated trainers that behave like people: they are sometimes wrong, often silent, late,
and busy while they speak.

A :class:`SimulatedHuman` watches the robot's steps end one after another
(:meth:`SimulatedHuman.watch`) and, now and then, says something about one of them. Its
:class:`HumanModel` holds how a person differs from the oracle:

- *consistency*: the share of feedbacks whose intended sign is the right one (the rest mean
  "good" for a wrong action, or "bad" for a right one);
- *silence*: the share of the steps the person is free to comment on that get no feedback at
  all; studies of real teachers saw about 30% (people stop commenting when the robot does well,
  or when they lose interest);
- *reaction delay*: from the end of the step to the start of speech, ``delay_shift +
  Gamma(delay_shape, delay_scale)`` seconds (default mean 0.8 s); the utterance's
  :attr:`Utterance.onset` is the feedback's time stamp that a
  :class:`voicereward.rl.credit.CreditWindow` credits back to the steps;
- *speech length*: an utterance lasts ``speech_seconds``; no new feedback starts meanwhile
  (steps that end while the person is still to start or still speaking get none);
- *corrections* (issue 30): a share ``correction_share`` of the feedbacks meant as "bad"
  say what the robot should have done instead (:func:`voicereward.rl.advice.correction_for`:
  "hold it" where it should have kept still, "lower it", "the other way", "a bit more",
  "less"), the rest are plain criticism. A person wrong about the step (the ``1 -
  consistency`` share), or an adversarial one (``advice_adversarial``), gives advice that
  points away from the right action (:func:`voicereward.rl.advice.misleading_correction`).
  The words are drawn from :data:`CORRECTION_PHRASES`.

*What* the person says is another trainer's (``speak``, any trainer of
:mod:`voicereward.rl.feedback`): the oracle's exact +/-1, a phrase's text sentiment, or a phrase
spoken by a synthetic voice through the real pipeline (voices, noise, the confidence gate),
called with the intended sign. Its ``None`` (not understood, or the gate unsure) passes
through: the person spoke, and nothing reached the learner. A correction reaches the learner
as ``(intent, advice)`` exactly from the oracle; a trainer that speaks corrections plugs in
with a ``correction(intent, advice, text)`` method (:meth:`SimulatedHuman.say_correction`):
the :class:`~voicereward.rl.feedback.VoiceTrainer` speaks the words in one of its voices
through the pipeline and passes on what the pipeline read (its value, intent and advice, or
nothing where the gate abstained), so a misheard "lift it" can reach the learner as "left
it", praise, or nothing. A trainer without one (the text trainer) is refused rather than
faked.

**The existing trainers are its settings.** :class:`~voicereward.rl.feedback.OracleTrainer` is
``HumanModel(consistency=1, silence=0)`` with ``speak=OracleTrainer()``;
``SignFlipTrainer(trainer, f)`` is consistency ``1 - f`` (flipping the intended sign, before
the words are chosen, rather than the value after them); the text and voice trainers are
``speak=TextTrainer(...)`` / ``speak=VoiceTrainer(...)``. The paper's schedules, one feedback
at a chosen step with no delay, need none of the timing.

**Seeds.** Silence, consistency and delay each draw from their own generator,
``numpy.random.default_rng([seed, 10 + i])``, and each draws once on every call of
:meth:`SimulatedHuman.watch`, used or not (the correction stream, ``[seed, 13]``, too; the
correction's phrase, ``[seed, 14]``, only when one is spoken): the ``n``-th step's draws are
fixed by the seed alone, so changing one rate (more silence, say) leaves the other streams'
draws, and so the other rates' effects, as they were. ``speak`` keeps its own draws (its
phrases and voices).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from voicereward.errors import UserError
from voicereward.rl.advice import correction_for, misleading_correction
from voicereward.rl.feedback import FeedbackTrainer, OracleTrainer, make_trainer

CORRECTION_PHRASES: dict[tuple[str, str | None], tuple[str, ...]] = {
    ("correction", "raise"): ("lift your end", "go up", "higher", "raise it a bit"),
    ("correction", "lower"): ("lower your end", "go down", "lower", "bring it down"),
    ("correction", "other_way"): ("the other way", "no, the other direction", "wrong way"),
    ("correction", "more"): ("more", "a bit more", "keep going", "further"),
    ("correction", "less"): ("less", "not so far", "too much, back a little"),
    ("hold", None): ("hold it", "stay there", "keep still", "stop right there"),
}
"""What the simulated person says for each correction (written for this module, apart from
every corpus split): the text a speaking trainer would synthesise (the exact trainer passes
the intent and advice on and needs no words)."""


@dataclass(frozen=True)
class HumanModel:
    """How a simulated person gives feedback (the module docstring has the model).

    :param consistency: probability that the intended sign is the right one, in [0, 1]
    :param silence: probability that a step the person is free to comment on gets no
        feedback, in [0, 1)
    :param delay_shift: the shortest reaction delay, from the step's end to the start of
        speech, seconds
    :param delay_shape: the delay above ``delay_shift`` is ``Gamma(delay_shape,
        delay_scale)``; its shape
    :param delay_scale: and its scale, seconds. The default ``0.3 + Gamma(2, 0.25)`` s has
        mean 0.8 s, mode 0.55 s and 90% of its delays within 0.39-1.49 s: spoken responses
        (verbal reaction and naming latencies) start about 0.5-1.2 s after what they answer,
        later than a key press (TAMER's Gamma(2, 0.28) s, mean 0.56 s), and nobody answers
        within 0.3 s. About 98% of these delays fall inside
        :data:`voicereward.rl.credit.DEFAULT_SPEECH_WINDOW` ([0.25, 1.75] s)
    :param speech_seconds: how long an utterance lasts; no new feedback starts meanwhile
    :param correction_share: share of the feedbacks meant as "bad" (about an action, when
        the caller says which) spoken as a correction instead of plain criticism, in [0, 1];
        0: today's evaluative person, whose draws and run keys are unchanged
    :param advice_adversarial: every correction points away from the right action (the
        sanity check that a learner uses the advice)
    """

    consistency: float = 1.0
    silence: float = 0.0
    delay_shift: float = 0.3
    delay_shape: float = 2.0
    delay_scale: float = 0.25
    speech_seconds: float = 1.0
    correction_share: float = 0.0
    advice_adversarial: bool = False

    def __post_init__(self) -> None:
        if not 0.0 <= self.consistency <= 1.0:
            raise UserError(f"consistency is a probability in [0, 1], got {self.consistency}")
        if not 0.0 <= self.silence < 1.0:
            raise UserError(f"silence is a probability in [0, 1), got {self.silence}")
        if not (math.isfinite(self.delay_shift) and self.delay_shift >= 0):
            raise UserError(f"delay_shift is a finite delay >= 0 s, got {self.delay_shift}")
        if not (self.delay_shape > 0 and self.delay_scale > 0):
            raise UserError(
                f"the delay's gamma needs delay_shape > 0 and delay_scale > 0, got "
                f"{self.delay_shape} and {self.delay_scale}"
            )
        if not (math.isfinite(self.speech_seconds) and self.speech_seconds >= 0):
            raise UserError(f"speech_seconds is a finite length >= 0 s, got {self.speech_seconds}")
        if not 0.0 <= self.correction_share <= 1.0:
            raise UserError(
                f"correction_share is a probability in [0, 1], got {self.correction_share}"
            )

    @property
    def mean_delay(self) -> float:
        """The mean reaction delay, seconds: ``delay_shift + delay_shape * delay_scale``."""
        return self.delay_shift + self.delay_shape * self.delay_scale


@dataclass(frozen=True)
class Utterance:
    """One feedback a simulated person gave.

    :param onset: when speech started, seconds: the feedback's time stamp
    :param about_step: the index of the step it comments on
    :param intended_good: the sign the person meant (after their consistency)
    :param value: what reached the learner: ``speak``'s value for ``intended_good`` (the
        oracle's, the text's or the voice pipeline's), ``None`` when the pipeline did not
        understand (spoken, but nothing to learn from)
    :param intent: what the learner heard it as (:data:`voicereward.language.intent.INTENTS`):
        ``praise``/``criticism`` for an evaluation, ``correction``/``hold`` for advice
    :param advice: a correction's direction (None otherwise)
    :param text: a correction's words (:data:`CORRECTION_PHRASES`); None for an evaluation,
        whose words are ``speak``'s
    """

    onset: float
    about_step: int
    intended_good: bool
    value: float | None
    intent: str | None = None
    advice: str | None = None
    text: str | None = None


class SimulatedHuman:
    """A simulated trainer with a person's consistency, silence, reaction delay and speech.

    :param model: the person's rates and delays
    :param speak: what they say for an intended sign: any trainer of
        :mod:`voicereward.rl.feedback` (a callable ``good -> float | None``); by default an
        :class:`~voicereward.rl.feedback.OracleTrainer` (exact +/-1)
    :param seed: seeds the silence, consistency and delay draws (``speak`` has its own seed)
    """

    def __init__(
        self, model: HumanModel = HumanModel(), speak: FeedbackTrainer | None = None, seed: int = 0
    ) -> None:
        self.model = model
        self.speak: FeedbackTrainer = OracleTrainer() if speak is None else speak
        self.label = (
            f"simulated human: {model.consistency:.0%} of signs right, {model.silence:.0%} of "
            f"free steps silent, delay {model.delay_shift:g} + Gamma({model.delay_shape:g}, "
            f"{model.delay_scale:g}) s (mean {model.mean_delay:.2f} s), "
            f"{model.speech_seconds:g} s utterances; speaking as {self.speak.label}"
        )
        if model.correction_share > 0:
            if not speaks_corrections(self.speak):
                raise UserError(
                    f"{self.speak.label!r} cannot speak corrections (no correction method, or "
                    "a voice trainer made without corrections); use the oracle or a voice "
                    "trainer with corrections, or correction_share 0"
                )
            self.label += f"; {model.correction_share:.0%} of criticisms as corrections" + (
                " pointing away from the right action" if model.advice_adversarial else ""
            )
        self._start(seed)

    def _start(self, seed: int) -> None:
        self.silence_rng, self.consistency_rng, self.delay_rng, self.correction_rng = (
            np.random.default_rng([seed, 10 + i]) for i in range(4)
        )
        self.phrase_rng = np.random.default_rng([seed, 14])
        self.busy_until = -math.inf  # the end of the last utterance (or of one still to come)

    def reseed(self, seed: int) -> None:
        """Draw from now on as a person made with ``seed`` would, not speaking (and reseed
        ``speak``, when it has ``reseed``)."""
        inner = getattr(self.speak, "reseed", None)
        if inner is not None:
            inner(seed)
        self._start(seed)

    def busy(self, time: float) -> bool:
        """Whether the person is about to speak or speaking at ``time`` (so says nothing new)."""
        return time < self.busy_until

    def watch(
        self,
        step: int,
        good: bool,
        step_end: float,
        action: int | None = None,
        optimal: int | None = None,
    ) -> Utterance | None:
        """The person sees step ``step`` end at ``step_end`` seconds and may comment on it.

        :param step: the step's index (kept in :attr:`Utterance.about_step`)
        :param good: whether the step was right (in the table task: the action taken was the
            optimal one, or the table is balanced: the caller's choice)
        :param step_end: when the step ended, seconds; calls come in order of time
        :param action: the action index the robot took (a correction is relative to it)
        :param optimal: the right action there (None: unknown, so no correction)
        :return: ``None`` when the person is busy (until the previous utterance's onset plus
            ``speech_seconds``) or silent; else the :class:`Utterance`, with onset
            ``step_end + delay`` and the intended sign ``good``, flipped with probability
            ``1 - consistency``; meant as "bad", a correction with probability
            ``correction_share`` (when ``action`` and ``optimal`` are given)
        """
        model = self.model
        silent = self.silence_rng.random() < model.silence  # every stream draws every call
        wrong = self.consistency_rng.random() >= model.consistency
        delay = model.delay_shift + self.delay_rng.gamma(model.delay_shape, model.delay_scale)
        corrects = self.correction_rng.random() < model.correction_share
        if self.busy(step_end) or silent:
            return None
        intended = bool(good) != wrong
        onset = step_end + float(delay)
        self.busy_until = onset + model.speech_seconds
        if not intended and corrects and action is not None and optimal is not None:
            # right about the step (and not adversarial): the correction that names it
            truthful = not wrong and not model.advice_adversarial and action != optimal
            rule = correction_for if truthful else misleading_correction
            intent, advice = rule(action, optimal)
            pool = CORRECTION_PHRASES[intent, advice]
            text = pool[int(self.phrase_rng.integers(len(pool)))]
            value, heard, heard_advice = self.say_correction(intent, advice, text)
            return Utterance(onset, step, intended, value, heard, heard_advice, text)
        value = self.speak(intended)
        intent = "praise" if intended else "criticism"
        return Utterance(onset, step, intended, None if value is None else float(value), intent)

    def say_correction(
        self, intent: str, advice: str | None, text: str
    ) -> tuple[float | None, str | None, str | None]:
        """What reaches the learner of a correction: ``(value, intent, advice)``.

        The exact trainer passes the intent and advice on as they were meant, with its
        criticism's value (a correction also says the action was wrong). A speaking
        trainer's ``correction(intent, advice, text)`` speaks ``text`` through the pipeline
        and returns what the pipeline read (``Feedback.reward/intent/advice``); a value of
        None where it understood nothing or the gate abstained."""
        speak_correction = getattr(self.speak, "correction", None)
        if speak_correction is not None:
            return speak_correction(intent, advice, text)
        value = self.speak(False)
        return (None if value is None else float(value), intent, advice)


def speaks_corrections(trainer: FeedbackTrainer) -> bool:
    """Whether a person speaking through ``trainer`` can correct: the oracle passes the
    meaning on; another trainer needs a ``correction`` method (and, where it says so, its
    ``speaks_corrections``)."""
    if isinstance(trainer, OracleTrainer):
        return True
    if not callable(getattr(trainer, "correction", None)):
        return False
    return bool(getattr(trainer, "speaks_corrections", True))


def human_trainer(
    speak: FeedbackTrainer | str,
    consistency: float = 1.0,
    silence: float = 0.0,
    seed: int = 0,
    **delays: float,
) -> SimulatedHuman:
    """A :class:`SimulatedHuman` with these rates.

    :param speak: the trainer whose words the person speaks, or a trainer kind of
        :data:`voicereward.rl.feedback.TRAINER_KINDS` (``"oracle"``, ``"text"``, ``"voice"``),
        made by :func:`voicereward.rl.feedback.make_trainer` with ``seed``
    :param consistency: probability that the intended sign is right
    :param silence: probability that a free step gets no feedback
    :param seed: seeds the person's draws (and a ``speak`` made from a kind)
    :param delays: other :class:`HumanModel` fields: ``delay_shift``, ``delay_shape``,
        ``delay_scale``, ``speech_seconds``, ``correction_share``, ``advice_adversarial``
    """
    allowed = {f.name for f in fields(HumanModel)} - {"consistency", "silence"}
    unknown = sorted(set(delays) - allowed)
    if unknown:
        raise UserError(f"unknown human model settings {unknown}; use some of {sorted(allowed)}")
    model = HumanModel(consistency=consistency, silence=silence, **delays)
    trainer = make_trainer(speak, seed) if isinstance(speak, str) else speak
    return SimulatedHuman(model, trainer, seed)
