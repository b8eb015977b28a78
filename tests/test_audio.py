"""voicereward.speech.audio: loading every accepted form, rejecting every bad one, resampling,
noise."""

import io
import tracemalloc

import numpy as np
import pytest
import soundfile as sf

from voicereward.errors import UserError
from voicereward.speech.audio import (
    SAMPLE_RATE,
    AudioError,
    add_noise,
    load_audio,
    pad_silence,
    resample,
    save_audio,
    trim_silence,
)


def tone(frequency: float, seconds: float, rate: int, amplitude: float = 0.5) -> np.ndarray:
    t = np.arange(int(seconds * rate)) / rate
    return (amplitude * np.sin(2 * np.pi * frequency * t)).astype(np.float32)


def encoded(samples: np.ndarray, rate: int, file_format: str, subtype: str | None = None):
    buffer = io.BytesIO()
    sf.write(buffer, samples, rate, format=file_format, subtype=subtype)
    return buffer.getvalue()


def test_audio_error_is_a_user_error():
    assert issubclass(AudioError, UserError)


@pytest.mark.parametrize("file_format", ["WAV", "FLAC", "OGG"])
def test_reads_files_from_paths_and_bytes(tmp_path, file_format):
    samples = tone(440, 0.5, 22050)
    data = encoded(samples, 22050, file_format)
    path = tmp_path / f"clip.{file_format.lower()}"
    path.write_bytes(data)
    for source in (path, str(path), data):
        audio = load_audio(source)
        assert audio.dtype == np.float32 and audio.ndim == 1
        assert abs(audio.size - SAMPLE_RATE // 2) <= 2


def test_array_needs_a_sample_rate():
    with pytest.raises(AudioError, match="sample_rate"):
        load_audio(np.zeros(100, dtype=np.float32))


def test_int16_pcm_is_scaled_and_stereo_is_averaged():
    left = (tone(440, 0.2, SAMPLE_RATE) * 32767).astype(np.int16)
    stereo = np.stack([left, np.zeros_like(left)], axis=1)
    audio = load_audio(stereo, SAMPLE_RATE)
    assert audio.shape == (left.size,)
    assert np.max(np.abs(audio)) == pytest.approx(0.25, abs=0.01)


def test_channels_first_arrays_are_accepted():
    mono = tone(300, 0.2, SAMPLE_RATE)
    assert load_audio(np.stack([mono, mono]), SAMPLE_RATE) == pytest.approx(mono, abs=1e-6)


def test_silence_is_valid_audio():
    assert not np.any(load_audio(np.zeros(SAMPLE_RATE, dtype=np.float32), SAMPLE_RATE))


def test_resampling_keeps_a_tone_below_the_new_nyquist():
    audio = load_audio(tone(1000, 1.0, 48000), 48000)
    assert audio.size == SAMPLE_RATE
    assert np.sqrt(np.mean(audio**2)) == pytest.approx(0.5 / np.sqrt(2), rel=0.02)


def test_resampling_is_anti_aliased():
    # 10 kHz is above 16 kHz's Nyquist (8 kHz): naive decimation would fold it to 6 kHz at
    # full amplitude; a proper low-pass filter removes it.
    audio = load_audio(tone(10000, 1.0, 48000), 48000)
    naive = tone(10000, 1.0, 48000)[::3]
    assert np.sqrt(np.mean(naive**2)) > 0.3
    assert np.sqrt(np.mean(audio[1000:-1000] ** 2)) < 0.005


def test_resample_handles_non_integer_ratios():
    assert resample(tone(440, 1.0, 44100), 44100).size == SAMPLE_RATE


def test_an_odd_sample_rate_resamples_cheaply_and_keeps_the_pitch():
    rate = 383_999  # 16000/383999 has no smaller terms: an exact polyphase filter is huge
    clip = tone(440, 0.5, rate)
    tracemalloc.start()
    try:
        resampled = resample(clip, rate)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 20_000_000  # the exact ratio's filter alone took 370 MB
    assert abs(resampled.size - SAMPLE_RATE // 2) <= 1
    spectrum = np.abs(np.fft.rfft(resampled * np.hanning(resampled.size)))
    peak_hz = np.argmax(spectrum) * SAMPLE_RATE / resampled.size
    assert abs(peak_hz - 440) <= 2


# --- every class of bad audio raises AudioError -------------------------------------------


def test_empty_array():
    with pytest.raises(AudioError, match="empty"):
        load_audio(np.zeros(0, dtype=np.float32), SAMPLE_RATE)


def test_zero_length_wav_file(tmp_path):
    path = tmp_path / "empty.wav"
    sf.write(path, np.zeros(0, dtype=np.float32), SAMPLE_RATE)
    with pytest.raises(AudioError, match="empty"):
        load_audio(path)


def test_empty_bytes():
    with pytest.raises(AudioError, match="not a readable audio file"):
        load_audio(b"")


def test_file_that_is_not_audio(tmp_path):
    path = tmp_path / "notes.wav"
    path.write_text("this is a text file, not a recording\n" * 20)
    with pytest.raises(AudioError, match="not a readable audio file"):
        load_audio(path)


def test_missing_file(tmp_path):
    with pytest.raises(AudioError, match="not found"):
        load_audio(tmp_path / "nothing.wav")


def test_truncated_wav():
    data = encoded(tone(440, 1.0, SAMPLE_RATE), SAMPLE_RATE, "WAV", "PCM_16")
    with pytest.raises(AudioError, match="truncated"):
        load_audio(data[: len(data) // 2])


def test_corrupt_flac():
    data = bytearray(encoded(tone(440, 1.0, SAMPLE_RATE), SAMPLE_RATE, "FLAC"))
    data[len(data) // 3 :] = bytes(len(data) - len(data) // 3)  # zero out the frames
    with pytest.raises(AudioError):
        load_audio(bytes(data))


def test_header_only_wav():
    data = encoded(tone(440, 1.0, SAMPLE_RATE), SAMPLE_RATE, "WAV", "PCM_16")
    with pytest.raises(AudioError):
        load_audio(data[:30])


@pytest.mark.parametrize("bad_value", [np.nan, np.inf, -np.inf])
def test_nan_and_inf_samples(bad_value):
    samples = tone(440, 0.1, SAMPLE_RATE)
    samples[10] = bad_value
    with pytest.raises(AudioError, match="NaN or infinite"):
        load_audio(samples, SAMPLE_RATE)


@pytest.mark.parametrize(
    "array",
    [
        np.zeros(100, dtype=np.int8),
        np.zeros(100, dtype=np.int64),
        np.zeros(100, dtype=np.complex64),
        np.zeros(100, dtype=bool),
        np.array(["a"] * 100),
        np.array([object()] * 100),
    ],
    ids=["int8", "int64", "complex", "bool", "str", "object"],
)
def test_wrong_dtype(array):
    with pytest.raises(AudioError, match="float or int16/int32"):
        load_audio(array, SAMPLE_RATE)


def test_too_many_dimensions():
    with pytest.raises(AudioError, match="shape"):
        load_audio(np.zeros((2, 2, 100), dtype=np.float32), SAMPLE_RATE)


def test_too_long_array_and_file(tmp_path):
    long_clip = np.zeros(SAMPLE_RATE * 3, dtype=np.float32)
    with pytest.raises(AudioError, match="limit is 2 s"):
        load_audio(long_clip, SAMPLE_RATE, max_seconds=2)
    path = tmp_path / "long.wav"
    sf.write(path, long_clip, SAMPLE_RATE)
    with pytest.raises(AudioError, match="limit is 2 s"):
        load_audio(path, max_seconds=2)
    assert load_audio(path, max_seconds=3).size == long_clip.size


def silent_flac(seconds: float, rate: int = 384_000, channels: int = 8) -> bytes:
    """Silence compresses to almost nothing: 10 s of this is a 32,788-byte file."""
    frames = np.zeros((int(seconds * rate), channels), dtype=np.int16)
    return encoded(frames, rate, "FLAC", "PCM_16")


def test_a_small_file_that_would_decode_huge_is_refused_before_decoding():
    flac = silent_flac(10.0)
    assert len(flac) < 40_000  # passes any byte cap; decoded as float64 it is 245 MB
    tracemalloc.start()
    try:
        with pytest.raises(AudioError, match="would decode to 30,720,000 samples"):
            load_audio(flac, max_seconds=10)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 5_000_000


def test_the_decoding_bound_follows_max_seconds_and_can_be_raised():
    flac = silent_flac(0.5)  # 1.5 M samples: over 10 s x 48 kHz stereo, under 30 s x that
    with pytest.raises(AudioError, match="raise max_samples"):
        load_audio(flac, max_seconds=10)
    assert load_audio(flac, max_seconds=30).size == 8000
    assert load_audio(flac, max_seconds=10, max_samples=2_000_000).size == 8000
    stereo_48k = encoded(np.zeros((480_000, 2), dtype=np.float32), 48_000, "WAV")
    assert load_audio(stereo_48k, max_seconds=10).size == 160_000  # 10 s of the budget rate


@pytest.mark.parametrize("rate", [0, -16000, 10, 999, 10_000_000, 16000.5, True, "16000"])
def test_absurd_sample_rates(rate):
    with pytest.raises(AudioError, match="sample rate"):
        load_audio(np.zeros(1000, dtype=np.float32), rate)


def test_unsupported_source_type():
    with pytest.raises(AudioError, match="cannot read audio from a list"):
        load_audio([0.0, 0.1, 0.2])


# --- helpers ------------------------------------------------------------------------------


def test_add_noise_reaches_the_requested_snr_and_is_seeded():
    clean = tone(440, 1.0, SAMPLE_RATE)
    noisy = add_noise(clean, 10.0, seed=3)
    noise = noisy - clean
    snr = 10 * np.log10(np.mean(clean**2) / np.mean(noise**2))
    assert snr == pytest.approx(10.0, abs=0.3)
    assert np.array_equal(noisy, add_noise(clean, 10.0, seed=3))
    assert not np.array_equal(noisy, add_noise(clean, 10.0, seed=4))


def test_add_noise_refuses_silence():
    with pytest.raises(AudioError, match="silent"):
        add_noise(np.zeros(100, dtype=np.float32), 10.0, seed=0)


def test_trim_and_pad_silence():
    speech = tone(440, 0.5, SAMPLE_RATE)
    padded = pad_silence(speech, 0.25, 0.5)
    assert padded.size == speech.size + SAMPLE_RATE // 4 + SAMPLE_RATE // 2
    trimmed = trim_silence(padded)
    assert abs(trimmed.size - speech.size) <= SAMPLE_RATE // 100
    assert trim_silence(np.zeros(1000, dtype=np.float32)).size == 0


def test_save_audio_round_trips(tmp_path):
    path = tmp_path / "out.wav"
    speech = tone(440, 0.5, SAMPLE_RATE)
    save_audio(path, speech)
    assert load_audio(path) == pytest.approx(speech, abs=1e-4)
