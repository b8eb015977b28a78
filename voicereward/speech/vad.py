"""Voice-activity detection: does a clip contain speech at all?

Every ASR engine runs this first, because recognisers invent text for non-speech: Whisper
hears "Thank you." in silence, which would become a positive reward. The detector is Silero
VAD (its ONNX model ships inside the ``silero-vad`` wheel), run directly with onnxruntime on
numpy arrays so that it needs neither torch nor a download.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from voicereward.errors import UserError
from voicereward.lazy import built_once
from voicereward.speech.audio import SAMPLE_RATE

FRAME_SAMPLES = 512
"""Silero VAD scores 32 ms frames at 16 kHz."""

_CONTEXT_SAMPLES = 64  # each frame is scored with the last 64 samples of the previous one
_STATE_SHAPE = (2, 1, 128)


@dataclass(frozen=True)
class SpeechDetector:
    """Decide whether audio holds speech from Silero VAD's per-frame speech probabilities.

    :param threshold: a frame counts as speech when its probability is at least this.
    :param min_speech_seconds: total speech needed for a clip to count as speech; shorter
        blips (a click, a cough-like burst of noise) do not.
    """

    threshold: float = 0.5
    min_speech_seconds: float = 0.15

    def has_speech(self, audio: np.ndarray) -> bool:
        """Whether the 16 kHz clip holds at least ``min_speech_seconds`` of speech."""
        speech_frames = int(np.sum(speech_probabilities(audio) >= self.threshold))
        return speech_frames * FRAME_SAMPLES / SAMPLE_RATE >= self.min_speech_seconds


DEFAULT_DETECTOR = SpeechDetector()
"""The detector every ASR engine uses unless told otherwise."""


def speech_probabilities(audio: np.ndarray) -> np.ndarray:
    """Silero VAD's speech probability for each 32 ms frame of a 16 kHz mono clip."""
    session = _session()
    samples = np.asarray(audio, dtype=np.float32)
    n_frames = -(-samples.size // FRAME_SAMPLES)
    padded = np.zeros(n_frames * FRAME_SAMPLES + _CONTEXT_SAMPLES, dtype=np.float32)
    padded[_CONTEXT_SAMPLES : _CONTEXT_SAMPLES + samples.size] = samples
    state = np.zeros(_STATE_SHAPE, dtype=np.float32)
    rate = np.array(SAMPLE_RATE, dtype=np.int64)
    probabilities = np.empty(n_frames, dtype=np.float32)
    for index in range(n_frames):
        start = index * FRAME_SAMPLES
        window = padded[start : start + _CONTEXT_SAMPLES + FRAME_SAMPLES][None, :]
        output, state = session.run(None, {"input": window, "state": state, "sr": rate})
        probabilities[index] = output[0, 0]
    return probabilities


@built_once
def _session():
    """The ONNX session, created once; ``run`` is thread-safe and the state is per call."""
    # find the model file without importing silero_vad: its import loads torch and calls
    # torch.set_num_threads(1), changing the calling thread's torch threads
    spec = importlib.util.find_spec("silero_vad")
    try:
        import onnxruntime
    except ImportError:
        spec = None
    if spec is None or not spec.submodule_search_locations:
        raise UserError(
            "voice-activity detection needs silero-vad and onnxruntime: "
            "pip install silero-vad onnxruntime"
        )
    model = Path(spec.submodule_search_locations[0]) / "data" / "silero_vad.onnx"
    options = onnxruntime.SessionOptions()
    options.intra_op_num_threads = 1
    options.inter_op_num_threads = 1
    return onnxruntime.InferenceSession(
        str(model), sess_options=options, providers=["CPUExecutionProvider"]
    )
