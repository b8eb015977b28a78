"""The calibrated gate: reason strings, the default threshold, and that the simulated voice
trainer and the live page abstain through the same gate (stand-in engines, a hand-made
calibrator; no ASR model)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from live_helpers import SMALL, wait_for, wav_bytes

from voicereward.live.session import LiveOptions, LiveSession
from voicereward.reward.calibration import SIGNALS, Calibrator
from voicereward.reward.pipeline import VoiceFeedback
from voicereward.rl.feedback import VoiceTrainer
from voicereward.speech.asr import Transcript
from voicereward.speech.audio import SAMPLE_RATE

SPEECH = (0.3 * np.sin(np.linspace(0, 900, SAMPLE_RATE))).astype(np.float32)


class NBestASR:
    """A Whisper-like stand-in: the clip's length picks (text, avg_logprob, alternatives)."""

    name = "nbest-asr"

    def __init__(self, script: dict[int, tuple[str, float, tuple[str, ...]]]):
        self.script = script

    def transcribe(self, audio, sample_rate=None):
        text, logprob, alternatives = self.script[len(audio)]
        return Transcript(
            text, float(np.exp(logprob)), self.name, 0.01, None, logprob, 0.01, alternatives
        )

    def transcribe_batch(self, audios, sample_rate=None):
        return [self.transcribe(a, sample_rate) for a in audios]


class Lexicon:
    name = "lexicon"
    scores = {"well done": 0.9, "not well done": -0.6, "well dumb": -0.4, "try again": -0.8}

    def score_batch(self, texts):
        return [self.scores[t] for t in texts]


def calibrator(min_confidence: float = 0.7) -> Calibrator:
    """P(right) driven by the n-best agreement and the token log-probability only."""
    weights = {"nbest_agreement": 3.0, "avg_logprob": 1.0}
    return Calibrator(
        signals=SIGNALS,
        mean=tuple(0.0 for _ in SIGNALS),
        scale=tuple(1.0 for _ in SIGNALS),
        coefficients=tuple(weights.get(name, 0.0) for name in SIGNALS),
        intercept=0.0,
        min_confidence=min_confidence,
        asr_engine=NBestASR.name,
        sentiment_model=Lexicon.name,
    )


SURE = 16000  # "well done", its alternatives agree
UNSURE = 16001  # "well done", but the alternatives mean the opposite
UPLOAD = 8000  # the live test's 0.5 s upload, heard like UNSURE
SCRIPT = {
    SURE: ("well done", -0.02, ("well done",)),
    UNSURE: ("well done", -0.02, ("not well done", "well dumb")),
    UPLOAD: ("well done", -0.02, ("not well done", "well dumb")),
}


def clip(length: int) -> np.ndarray:
    return np.resize(SPEECH, length)


def listener(**options) -> VoiceFeedback:
    return VoiceFeedback(NBestASR(SCRIPT), Lexicon(), calibrator=calibrator(), **options)


def test_the_default_gate_is_the_calibrators_threshold_and_names_the_weak_signal():
    feedback = listener()
    assert feedback.calibrated and feedback.min_confidence == 0.7
    sure, unsure = feedback.batch([clip(SURE), clip(UNSURE)], sample_rate=SAMPLE_RATE)
    assert sure.reward == pytest.approx(0.9) and sure.confidence > 0.9 and sure.reason is None
    assert unsure.reward is None and unsure.score == pytest.approx(0.9)
    assert unsure.confidence < 0.7
    assert unsure.reason.startswith(f"confidence {unsure.confidence:.2f} below 0.70")
    assert "weakest signal: n-best sentiment agreement -0.03" in unsure.reason
    assert unsure.signals["nbest_agreement"] == pytest.approx((0.9 - 0.6 - 0.4) / 3)


def test_min_confidence_none_always_answers_and_a_number_overrides_the_default():
    assert listener(min_confidence=None)(clip(UNSURE), SAMPLE_RATE).reward == pytest.approx(0.9)
    strict = listener(min_confidence=0.99)(clip(SURE), SAMPLE_RATE)
    assert strict.reward is None and "below 0.99" in strict.reason


def test_a_calibrator_for_another_pair_is_not_applied():
    mismatch = dataclasses.replace(calibrator(), asr_engine="whisper:base")
    feedback = VoiceFeedback(NBestASR(SCRIPT), Lexicon(), calibrator=mismatch)
    assert not feedback.calibrated and feedback.min_confidence is None
    result = feedback(clip(UNSURE), SAMPLE_RATE)
    assert result.confidence is None and result.reward == pytest.approx(0.9)
    assert result.signals is not None  # measured all the same, for a refit


def test_the_simulated_trainer_and_the_live_page_abstain_through_the_same_gate(tmp_path):
    feedback = listener()
    # the voice trainer: its to_reward is the gated pipeline, clips memoised per phrase
    trainer = VoiceTrainer(
        speak=lambda text, voice: clip(SURE if text == "Well done" else UNSURE),
        to_reward=lambda audio: feedback.reward(audio, SAMPLE_RATE),
        phrases=[_Phrase("Well done", 1), _Phrase("Good", 1), _Phrase("Try again", -1)],
        voices=["v"],
    )
    assert trainer.clip_value("v", "Well done") == pytest.approx(0.9)
    assert trainer.clip_value("v", "Good") is None  # the unsure clip: no feedback
    # the live page: the same object listens to an upload
    options = LiveOptions(wait_seconds=0, checkpoint_seconds=0.05, eval_seconds=60)
    session = LiveSession(str(tmp_path), feedback, SMALL, options)
    session.start()
    try:
        step = wait_for(lambda: session.snapshot()["waiting"])
        result = session.give_feedback(step["step"], wav_bytes())
        assert not result.applied
        assert "weakest signal: n-best sentiment agreement" in result.message
        assert session.snapshot()["waiting"]["step"] == step["step"]  # it asks again
    finally:
        session.stop()


class _Phrase:
    def __init__(self, text: str, label: int) -> None:
        self.text, self.label = text, label
