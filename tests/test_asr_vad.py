"""voicereward.speech.vad: speech is detected; silence, tones and noise are not."""

import numpy as np
import pytest

from voicereward.speech.audio import SAMPLE_RATE, add_noise
from voicereward.speech.tts import synthesize
from voicereward.speech.vad import DEFAULT_DETECTOR, speech_probabilities


def _tone(frequency: float, seconds: float = 1.0) -> np.ndarray:
    t = np.arange(int(seconds * SAMPLE_RATE)) / SAMPLE_RATE
    return (0.5 * np.sin(2 * np.pi * frequency * t)).astype(np.float32)


@pytest.mark.parametrize(
    "audio",
    [
        np.zeros(SAMPLE_RATE, dtype=np.float32),
        _tone(440),
        _tone(1000),
        (0.1 * np.random.default_rng(0).standard_normal(2 * SAMPLE_RATE)).astype(np.float32),
        np.zeros(10, dtype=np.float32),
    ],
    ids=["silence", "tone-440", "tone-1k", "white-noise", "ten-samples"],
)
def test_non_speech_is_not_speech(audio):
    assert not DEFAULT_DETECTOR.has_speech(audio)


@pytest.mark.parametrize("voice", ["en-us", "en-us+f3", "ko"])
def test_synthesized_speech_is_speech(voice):
    assert DEFAULT_DETECTOR.has_speech(synthesize("Good job, well done", voice))


def test_noisy_speech_is_still_speech():
    assert DEFAULT_DETECTOR.has_speech(add_noise(synthesize("Try again"), 10.0, seed=0))


def test_one_probability_per_32_ms_frame():
    probabilities = speech_probabilities(np.zeros(SAMPLE_RATE, dtype=np.float32))
    assert probabilities.shape == (-(-SAMPLE_RATE // 512),)
    assert np.all((probabilities >= 0) & (probabilities <= 1))
