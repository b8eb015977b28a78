"""Formats libsndfile cannot read (a phone's .m4a/AAC, .webm/Opus) decode through FFmpeg's
decoders in PyAV, under the same duration and size limits, and fail as AudioError."""

from __future__ import annotations

import io

import numpy as np
import pytest

from voicereward.speech.audio import SAMPLE_RATE, AudioError, load_audio

av = pytest.importorskip("av")  # PyAV comes with faster-whisper, a core dependency


def encode(samples: np.ndarray, rate: int, container: str, codec: str, channels: int = 1):
    """``samples`` (mono) encoded as ``codec`` in ``container``, as bytes."""
    layout = "mono" if channels == 1 else "stereo"
    buffer = io.BytesIO()
    with av.open(buffer, "w", format=container) as out:
        stream = out.add_stream(codec, rate=rate)
        stream.layout = layout
        planes = np.repeat(samples[None, :], channels, axis=0).astype(np.float32)
        fmt = "fltp" if codec == "aac" else "flt"
        array = planes if fmt == "fltp" else planes.T.reshape(1, -1)
        frame = av.AudioFrame.from_ndarray(array, format=fmt, layout=layout)
        frame.rate = rate
        for packet in stream.encode(frame):
            out.mux(packet)
        for packet in stream.encode(None):
            out.mux(packet)
    return buffer.getvalue()


def tone(seconds: float, rate: int, hz: float = 440.0) -> np.ndarray:
    t = np.arange(int(seconds * rate)) / rate
    return 0.5 * np.sin(2 * np.pi * hz * t)


def peak_hz(samples: np.ndarray) -> float:
    spectrum = np.abs(np.fft.rfft(samples))
    return float(np.argmax(spectrum) * SAMPLE_RATE / len(samples))


@pytest.mark.parametrize(
    ("container", "codec", "channels", "suffix"),
    [("mp4", "aac", 1, ".m4a"), ("mp4", "aac", 2, ".m4a"), ("webm", "libopus", 1, ".webm")],
)
def test_phone_formats_decode_from_paths_and_bytes(tmp_path, container, codec, channels, suffix):
    if codec not in av.codecs_available:
        pytest.skip(f"this PyAV build has no {codec} encoder")
    data = encode(tone(1.0, 48000), 48000, container, codec, channels)
    path = tmp_path / f"clip{suffix}"
    path.write_bytes(data)
    for source in (path, data):
        samples = load_audio(source)
        assert samples.dtype == np.float32
        # encoders pad a few ms (AAC's priming frames): about one second at 16 kHz
        assert abs(len(samples) / SAMPLE_RATE - 1.0) < 0.1
        assert abs(peak_hz(samples) - 440.0) < 5.0


def test_the_limits_hold_for_ffmpeg_formats():
    data = encode(tone(2.0, 44100), 44100, "mp4", "aac")
    assert len(load_audio(data)) > SAMPLE_RATE
    with pytest.raises(AudioError, match="limit"):
        load_audio(data, max_seconds=1.0)
    with pytest.raises(AudioError, match="samples"):
        load_audio(data, max_samples=20_000)


def test_a_truncated_or_garbled_m4a_is_an_audio_error():
    data = encode(tone(1.0, 44100), 44100, "mp4", "aac")
    for bad in (data[: len(data) // 3], data[:64] + bytes(len(data) - 64), b"ftypM4A " * 50):
        with pytest.raises(AudioError):
            load_audio(bad)
