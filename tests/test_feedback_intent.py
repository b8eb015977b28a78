"""Feedback.intent and Feedback.advice: read beside the score, never changing the reward."""

from __future__ import annotations

import numpy as np
import pytest

from voicereward.errors import UserError
from voicereward.reward.calibration import PHRASES_CALIBRATOR_PATH, Calibrator
from voicereward.reward.pipeline import VoiceFeedback
from voicereward.speech.asr import Transcript
from voicereward.speech.audio import SAMPLE_RATE

SPEECH = np.sin(np.linspace(0, 400, SAMPLE_RATE)).astype(np.float32) * 0.3
SAID = ["Up a bit, please.", "No, the other way.", "Keep still.", "Well done.", ""]


class ScriptedASR:
    """Hears the text whose index is the clip's length minus one second of samples; the
    n-best alternatives make the pipeline score (and read) more texts than it reports."""

    name = "scripted-asr"

    def transcribe(self, audio, sample_rate=None):
        text = SAID[len(audio) - SAMPLE_RATE]
        alternatives = (text + " now",) if text else ()
        reason = None if text else "no speech detected"
        return Transcript(
            text, 0.9 if text else None, self.name, 0.01, reason, -0.2, 0.01, alternatives
        )

    def transcribe_batch(self, audios, sample_rate=None):
        return [self.transcribe(a, sample_rate) for a in audios]


def clips() -> list[np.ndarray]:
    return [np.resize(SPEECH, SAMPLE_RATE + i) for i in range(len(SAID))]


@pytest.fixture(scope="module")
def heard():
    """The same clips through the default student with intents on and off, ungated."""
    with_intents = VoiceFeedback(ScriptedASR(), min_confidence=None, calibrator=None)
    without = VoiceFeedback(
        ScriptedASR(), with_intents.sentiment, min_confidence=None, calibrator=None, intents=False
    )
    return (
        with_intents.batch(clips(), sample_rate=SAMPLE_RATE),
        without.batch(clips(), sample_rate=SAMPLE_RATE),
    )


def test_intents_are_read_by_default_and_the_reward_does_not_change(heard):
    with_intents, without = heard
    assert [f.reward for f in with_intents] == pytest.approx([f.reward for f in without])
    assert all(f.intent is None and f.advice is None for f in without)


def test_each_feedback_carries_the_intent_of_its_own_transcript(heard):
    with_intents, _ = heard
    got = [(f.intent, f.advice) for f in with_intents]
    assert got == [
        ("correction", "raise"),
        ("correction", "other_way"),
        ("hold", None),
        ("praise", None),
        (None, None),  # nothing heard: no intent
    ]
    assert all(0.0 < f.intent_confidence <= 1.0 for f in with_intents[:4])
    assert with_intents[0].to_dict()["advice"] == "raise"


class LexiconSentiment:
    name = "lexicon"

    def score_batch(self, texts):
        return [0.5 for _ in texts]


def test_intents_need_the_default_student():
    assert VoiceFeedback(ScriptedASR(), LexiconSentiment(), calibrator=None).intent_reader is None
    with pytest.raises(UserError, match="default sentiment model"):
        VoiceFeedback(ScriptedASR(), LexiconSentiment(), calibrator=None, intents=True)


def test_the_phrase_gate_stays_available_for_closed_vocabulary_use():
    phrases = Calibrator.load(PHRASES_CALIBRATOR_PATH)
    assert "phrase_distance" in phrases.signals
    default = Calibrator.load()
    assert "phrase_distance" not in default.signals
    chosen = VoiceFeedback(ScriptedASR(), LexiconSentiment(), calibrator="phrases").calibrator
    assert chosen.to_dict() == phrases.to_dict()
