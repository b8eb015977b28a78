"""Shared pieces of the live-session tests: a small fast session config, a scripted
listener standing in for the speech pipeline, and polling."""

from __future__ import annotations

import io
import time

import numpy as np
import soundfile as sf

from voicereward.reward.pipeline import Feedback
from voicereward.rl.env import ImageConfig, TableTaskConfig

SMALL = {
    "episodes": 40,
    "voice_feedbacks": 12,
    "seed": 3,
    "task": TableTaskConfig(images=ImageConfig(train_per_class=4, test_per_class=2, nuisance=0.0)),
}
"""A session that renders 30 images and trains 40 episodes: seconds, not minutes."""

LOCAL_URL = "http://127.0.0.1:8000"
"""The address test clients use: the server accepts only its own Host names (DNS rebinding)."""


def wav_bytes(seconds: float = 0.5) -> bytes:
    """A short tone as WAV bytes (the scripted listener ignores what it says)."""
    samples = 0.3 * np.sin(2 * np.pi * 440 * np.arange(int(16000 * seconds)) / 16000)
    buffer = io.BytesIO()
    sf.write(buffer, samples, 16000, format="WAV", subtype="PCM_16")
    return buffer.getvalue()


def spoken_wav_bytes(
    text: str | None = None, rate: int = 16000, samples: np.ndarray | None = None
) -> bytes:
    """``text`` spoken by espeak-ng (or the 16 kHz ``samples`` given), as 16-bit mono WAV
    bytes at ``rate`` Hz: what the page's recorder uploads (at the microphone's rate)."""
    from voicereward.speech.audio import resample
    from voicereward.speech.tts import synthesize

    audio = synthesize(text) if samples is None else samples
    buffer = io.BytesIO()
    sf.write(buffer, resample(audio, 16000, rate), rate, format="WAV", subtype="PCM_16")
    return buffer.getvalue()


class ScriptedListener:
    """Stands in for VoiceFeedback: hears whatever value the test sets next."""

    def __init__(self) -> None:
        self.reward: float | None = 1.0
        self.intent: str | None = None  # what it "understood" (None: no intent reader)
        self.advice: str | None = None
        self.heard = 0

    def __call__(self, samples: np.ndarray, sample_rate: int) -> Feedback:
        self.heard += 1
        return Feedback(
            transcript="scripted" if self.reward is not None else "",
            score=self.reward,
            reward=self.reward,
            confidence=None,
            reason=None if self.reward is not None else "nothing recognised",
            asr_engine="scripted",
            sentiment_model="scripted",
            asr_seconds=0.0,
            sentiment_seconds=0.0,
            seconds=0.0,
            intent=self.intent,
            advice=self.advice,
            intent_confidence=None if self.intent is None else 0.9,
        )


def wait_for(predicate, timeout: float = 20.0):
    """Poll until ``predicate()`` is truthy; return its value."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.005)
    raise AssertionError("timed out waiting")
