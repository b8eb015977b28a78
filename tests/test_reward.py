"""VoiceFeedback's own logic: scaling, gating, no-feedback reasons, errors, thread-safety.

Every test here uses small stand-in engines (``FakeASR``, ``FakeSentiment``) so that it tests
this module's logic alone; the real embedded models on synthesized speech are run by
``test_reward_cli.py``.
"""

from __future__ import annotations

import threading

import numpy as np
import pytest

from voicereward.reward.pipeline import VoiceFeedback
from voicereward.speech.asr import Transcript
from voicereward.speech.audio import SAMPLE_RATE, AudioError

SPEECH = np.sin(np.linspace(0, 400, SAMPLE_RATE)).astype(np.float32) * 0.3


class FakeASR:
    """Returns a scripted transcript per call; the clip's length picks the script entry."""

    name = "fake-asr"

    def __init__(self, texts: dict[int, tuple[str, float | None]]):
        self.texts = texts

    def transcribe(self, audio, sample_rate=None):
        assert sample_rate == SAMPLE_RATE
        text, confidence = self.texts[len(audio)]
        reason = None if text else "no speech detected"
        return Transcript(text, confidence, self.name, 0.01, reason)

    def transcribe_batch(self, audios, sample_rate=None):
        return [self.transcribe(a, sample_rate) for a in audios]


class FakeSentiment:
    name = "fake-sentiment"
    lexicon = {"well done": 0.8, "try again": -0.5, "pick up the cup": 0.05}

    def score_batch(self, texts):
        return [self.lexicon[t] for t in texts]


def clip(samples: int) -> np.ndarray:
    return np.resize(SPEECH, samples)


def make(texts, **options) -> VoiceFeedback:
    return VoiceFeedback(FakeASR(texts), FakeSentiment(), **options)


def test_reward_is_the_scaled_sentiment_of_the_transcript():
    feedback = make({16000: ("well done", 0.9), 16001: ("try again", 0.9)}, scale=2.0)
    good, bad = feedback.batch([clip(16000), clip(16001)], sample_rate=SAMPLE_RATE)
    assert good.reward == pytest.approx(1.6) and good.transcript == "well done"
    assert bad.reward == pytest.approx(-1.0) and bad.reason is None
    assert good.asr_engine == "fake-asr" and good.sentiment_model == "fake-sentiment"


def test_no_speech_gives_none_with_the_engines_reason():
    result = make({16000: ("", None)})(clip(16000), SAMPLE_RATE)
    assert result.reward is None and result.score is None
    assert result.reason == "no speech detected" and result.transcript == ""


def test_confidence_gate_and_neutral_gate():
    feedback = make(
        {16000: ("well done", 0.2), 16001: ("pick up the cup", 0.9)},
        min_confidence=0.5,
        min_magnitude=0.2,
    )
    low, neutral = feedback.batch([clip(16000), clip(16001)], sample_rate=SAMPLE_RATE)
    assert low.reward is None and low.reason == "ASR confidence 0.20 below 0.50"
    assert neutral.reward is None and neutral.reason == "neutral: |score| 0.05 below 0.20"
    assert neutral.score == pytest.approx(0.05)


@pytest.mark.parametrize(
    "bad",
    [
        np.zeros(0, np.float32),
        np.full(16000, np.nan, np.float32),
        b"not audio at all",
        "/no/such/file.wav",
    ],
    ids=["empty", "nan", "bytes", "missing-file"],
)
def test_invalid_audio_gives_none_not_an_exception(bad):
    result = make({})(bad, SAMPLE_RATE)
    assert result.reward is None and result.reason.startswith("invalid audio")


def test_invalid_audio_raises_when_strict():
    with pytest.raises(AudioError):
        make({}, strict=True)(np.zeros(0, np.float32), SAMPLE_RATE)


def test_a_failing_engine_gives_none_for_that_clip_only():
    class Flaky(FakeASR):
        def transcribe(self, audio, sample_rate=None):
            if len(audio) == 16001:
                raise RuntimeError("decoder exploded")
            return super().transcribe(audio, sample_rate)

    feedback = VoiceFeedback(Flaky({16000: ("well done", None)}), FakeSentiment())
    ok, broken = feedback.batch([clip(16000), clip(16001)], sample_rate=SAMPLE_RATE)
    assert ok.reward == pytest.approx(0.8)
    assert broken.reward is None and "decoder exploded" in broken.reason


def test_batch_keeps_order_with_invalid_clips_in_between():
    feedback = make({16000: ("well done", None), 16001: ("try again", None)})
    results = feedback.batch(
        [clip(16000), np.zeros(0, np.float32), clip(16001)], sample_rate=SAMPLE_RATE
    )
    assert [r.transcript for r in results] == ["well done", "", "try again"]
    assert results[1].reason.startswith("invalid audio")


def test_shared_voice_feedback_is_thread_safe():
    texts = {16000 + i: (["well done", "try again"][i % 2], None) for i in range(8)}
    feedback = make(texts)
    expected = {length: FakeSentiment.lexicon[text] for length, (text, _) in texts.items()}
    errors: list[str] = []

    def worker(offset: int) -> None:
        for n in range(50):
            length = 16000 + (offset + n) % 8
            got = feedback.reward(clip(length), SAMPLE_RATE)
            if got != pytest.approx(expected[length]):
                errors.append(f"{length}: {got}")

    threads = [threading.Thread(target=worker, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
