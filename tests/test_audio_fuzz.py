"""Fuzzing voicereward.speech.audio.load_audio: random bytes and mutated WAV/FLAC/OGG files give
usable samples or an AudioError, never another exception, and never cost more memory than
the decoding bound allows.

Deterministic (``derandomize``) so that the default run is reproducible;
``VOICEREWARD_FUZZ_EXAMPLES=50000`` searches longer.
"""

from __future__ import annotations

import io
import os
import struct
import tracemalloc

import numpy as np
import soundfile as sf
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from voicereward.speech.audio import SAMPLE_RATE, AudioError, load_audio

MAX_SECONDS = 10.0
MEMORY_BOUND = 48_000_000
"""Peak traced memory of one call. The decoding budget (10 s of 48 kHz stereo) is 7.7 MB as
float64; mono mixing and resampling take a few copies of it."""

EXAMPLES = int(os.environ.get("VOICEREWARD_FUZZ_EXAMPLES", "2000"))


def _encoded(rate: int, channels: int, file_format: str, subtype: str) -> bytes:
    t = np.arange(int(0.05 * rate)) / rate
    tone = 0.4 * np.sin(2 * np.pi * 440 * t)
    buffer = io.BytesIO()
    sf.write(buffer, np.stack([tone] * channels, axis=1), rate, format=file_format, subtype=subtype)
    return buffer.getvalue()


SEEDS = [
    _encoded(16000, 1, "WAV", "PCM_16"),
    _encoded(44100, 2, "WAV", "FLOAT"),
    _encoded(8000, 1, "WAV", "ULAW"),
    _encoded(22050, 2, "FLAC", "PCM_24"),
    _encoded(48000, 1, "OGG", "VORBIS"),
]


def _silent_flac() -> bytes:
    """The upload of the security probe: 32,788 bytes, 8 channels at 384 kHz, 10.0 s."""
    buffer = io.BytesIO()
    sf.write(buffer, np.zeros((3_840_000, 8), dtype=np.int16), 384_000, format="FLAC")
    return buffer.getvalue()


def _wav_header(channels: int, rate: int, bits: int, data_bytes: int, tag: int = 1) -> bytes:
    """A WAV header whose fields are whatever the fuzzer chose (the data may be missing)."""
    block = channels * max(bits // 8, 1)
    fmt = struct.pack(
        "<HHIIHH", tag, channels, rate, (rate * block) & 0xFFFFFFFF, block & 0xFFFF, bits
    )
    riff_size = (4 + 8 + len(fmt) + 8 + data_bytes) & 0xFFFFFFFF
    return (
        b"RIFF"
        + struct.pack("<I", riff_size)
        + b"WAVEfmt "
        + struct.pack("<I", len(fmt))
        + fmt
        + b"data"
        + struct.pack("<I", data_bytes & 0xFFFFFFFF)
    )


@st.composite
def mutated(draw) -> bytes:
    """A valid file with bytes overwritten (mostly in the header), cut, or extended."""
    data = bytearray(draw(st.sampled_from(SEEDS)))
    for _ in range(draw(st.integers(1, 8))):
        header_only = draw(st.booleans())
        end = min(len(data), 96) if header_only else len(data)
        position = draw(st.integers(0, end - 1))
        patch = draw(st.binary(min_size=1, max_size=4))
        data[position : position + len(patch)] = patch
    if draw(st.booleans()):
        data = data[: draw(st.integers(0, len(data)))]
    return bytes(data)


@st.composite
def forged_wav(draw) -> bytes:
    """A WAV header promising any channel count, rate, sample size and length."""
    header = _wav_header(
        channels=draw(st.integers(0, 0xFFFF)),
        rate=draw(
            st.one_of(
                st.sampled_from([0, 1, 8000, 16000, 48000, 384000, 0xFFFFFFFF]),
                st.integers(900, 400_000),  # odd rates: resampling ratios with large terms
            )
        ),
        bits=draw(st.sampled_from([0, 1, 8, 16, 24, 32, 64, 0xFFFF])),
        data_bytes=draw(st.integers(0, 0xFFFFFFFF)),
        tag=draw(st.sampled_from([1, 3, 6, 7, 0xFFFE, 0])),
    )
    return header + draw(st.binary(max_size=512))


inputs = st.one_of(st.binary(max_size=2048), mutated(), forged_wav())


@settings(
    max_examples=EXAMPLES,
    derandomize=True,
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(inputs)
@example(_silent_flac())
@example(_wav_header(channels=8, rate=384000, bits=16, data_bytes=61_440_000) + b"\0" * 30_000)
@example(_wav_header(channels=1, rate=383_999, bits=16, data_bytes=2000) + b"\0" * 2000)
def test_load_audio_gives_samples_or_an_audio_error_within_the_memory_bound(data: bytes):
    tracemalloc.start()
    try:
        samples = load_audio(data, max_seconds=MAX_SECONDS)
    except AudioError:
        samples = None
    finally:
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    assert peak <= MEMORY_BOUND, f"{peak:,} bytes traced for a {len(data)}-byte input"
    if samples is not None:
        assert samples.dtype == np.float32 and samples.ndim == 1
        assert 0 < samples.size <= MAX_SECONDS * SAMPLE_RATE + 1
        assert np.all(np.isfinite(samples))
