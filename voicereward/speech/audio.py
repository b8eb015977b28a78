"""Loading, validating, resampling and noising audio.

Everything that enters the toolkit as sound goes through :func:`load_audio`, which returns
mono float32 samples at :data:`SAMPLE_RATE` (16 kHz, what every ASR engine here expects) or
raises :class:`AudioError` with a message that says what is wrong with the input. All-silent
audio is valid: it is the speech detector's job to call it "no speech".
"""

from __future__ import annotations

import io
import os
from fractions import Fraction
from pathlib import Path

import numpy as np
import soundfile as sf
from scipy.signal import resample_poly

from voicereward.errors import UserError

SAMPLE_RATE = 16000
"""The sample rate (Hz) of every array this module returns."""

MIN_SAMPLE_RATE = 1000
MAX_SAMPLE_RATE = 384000
"""Rates outside [MIN_SAMPLE_RATE, MAX_SAMPLE_RATE] are treated as a mistake, not as audio."""

MAX_CHANNELS = 16

MAX_SAMPLES_PER_SECOND = 2 * 48000
"""Decoding budget per second of ``max_seconds``: what 48 kHz stereo needs. A file whose
header promises more decoded samples (frames x channels) is refused before it is decoded: a
32 kB FLAC of 8 channels at 384 kHz would otherwise decode to 245 MB of float64."""

MAX_RATIO_TERM = 1000
"""Resampling ratios use terms of at most this (44.1 -> 16 kHz is 160/441, exact). The
polyphase filter grows with the terms: an odd rate such as 383,999 Hz (16000/383999) would
cost 10 s and 370 MB for a 50 ms clip. Such a rate is resampled by the nearest ratio within
the bound instead, off by well under 0.1% (an inaudible pitch and length change)."""

AudioSource = str | os.PathLike | bytes | bytearray | memoryview | np.ndarray
"""What :func:`load_audio` accepts: a path, the bytes of an audio file, or an array."""

# Integer PCM arrays are scaled by their full-scale value; other dtypes are refused.
_PCM_FULL_SCALE = {np.dtype(np.int16): 32768.0, np.dtype(np.int32): 2147483648.0}


class AudioError(UserError):
    """The audio given cannot be used (empty, unreadable, corrupt, too long, bad values...)."""


def load_audio(
    source: AudioSource,
    sample_rate: int | None = None,
    *,
    max_seconds: float = 30.0,
    max_samples: int | None = None,
) -> np.ndarray:
    """Load and validate audio, returning mono float32 samples at 16 kHz.

    :param source: a path to an audio file (anything libsndfile reads: wav, flac, ogg...;
        other formats, such as a phone's .m4a/AAC or .webm, through FFmpeg's decoders in
        PyAV, under the same limits), the raw bytes of such a file, or a numpy array of
        samples, shaped ``(frames,)`` or ``(frames, channels)``, float or int16/int32 PCM.
    :param sample_rate: the rate of ``source`` in Hz; required for arrays, ignored for files
        (whose header carries the rate).
    :param max_seconds: longest accepted duration; longer input raises :class:`AudioError`.
    :param max_samples: most samples (frames x channels) a file may decode to, checked on its
        header before decoding; default ``max_seconds`` x :data:`MAX_SAMPLES_PER_SECOND`
        (48 kHz stereo). Raise it for multichannel or high-rate recordings.
    :return: 1-D float32 array at :data:`SAMPLE_RATE`; channels are averaged, other rates are
        resampled with an anti-aliasing polyphase filter.
    :raises AudioError: for empty, unreadable, truncated or corrupt input, NaN/inf samples, an
        unsupported dtype, an absurd sample rate, input longer than ``max_seconds``, or a file
        that would decode to more than ``max_samples`` samples.
    """
    if max_samples is None:
        max_samples = int(max_seconds * MAX_SAMPLES_PER_SECOND)
    if isinstance(source, np.ndarray):
        if sample_rate is None:
            raise AudioError("an audio array needs its sample rate: pass sample_rate=<Hz>")
        mono, rate = _to_mono(_array_to_float(source)), _check_rate(sample_rate)
    elif isinstance(source, (bytes, bytearray, memoryview)):
        file = io.BytesIO(bytes(source))
        mono, rate = _read_file(file, "the audio bytes", max_seconds, max_samples)
    elif isinstance(source, (str, os.PathLike)):
        path = Path(source)
        if not path.is_file():
            what = "is not a file" if path.exists() else "not found"
            raise AudioError(f"audio file {what}: {path}")
        mono, rate = _read_file(path, str(path), max_seconds, max_samples)
    else:
        raise AudioError(
            f"cannot read audio from a {type(source).__name__}: "
            "give a file path, the bytes of an audio file, or a numpy array with sample_rate"
        )
    _check_samples(mono, rate, max_seconds)
    return resample(mono, rate, SAMPLE_RATE)


def resample(samples: np.ndarray, from_rate: int, to_rate: int = SAMPLE_RATE) -> np.ndarray:
    """Resample 1-D audio with an anti-aliased polyphase filter; returns float32.

    The ratio's terms are kept to at most :data:`MAX_RATIO_TERM` (see there).
    """
    if from_rate == to_rate:
        return samples.astype(np.float32, copy=False)
    up, down = _ratio(int(from_rate), int(to_rate))
    resampled = resample_poly(samples.astype(np.float64), up, down)
    return resampled.astype(np.float32)


def _ratio(from_rate: int, to_rate: int) -> tuple[int, int]:
    """``(up, down)``: the exact ratio, or the nearest one whose terms fit the bound."""
    exact = Fraction(to_rate, from_rate)
    if exact <= 1:
        ratio = exact.limit_denominator(MAX_RATIO_TERM)
    else:
        ratio = 1 / (1 / exact).limit_denominator(MAX_RATIO_TERM)
    return ratio.numerator, ratio.denominator


def save_audio(path: str | os.PathLike, samples: np.ndarray, sample_rate: int = SAMPLE_RATE):
    """Write mono audio as a 16-bit PCM WAV file (byte-for-byte deterministic)."""
    clipped = np.clip(np.asarray(samples, dtype=np.float64), -1.0, 1.0)
    sf.write(str(path), clipped, sample_rate, subtype="PCM_16", format="WAV")


def add_noise(audio: np.ndarray, snr_db: float, seed: int) -> np.ndarray:
    """Mix white Gaussian noise into ``audio`` at a signal-to-noise ratio of ``snr_db``.

    The signal power is the mean power of the whole clip (trim its silence first for an SNR
    over speech only). The same ``seed`` gives the same noise.

    :raises AudioError: if the clip is all zeros (its SNR is undefined).
    """
    samples = np.asarray(audio, dtype=np.float64)
    signal_power = float(np.mean(samples**2)) if samples.size else 0.0
    if signal_power == 0.0:
        raise AudioError("cannot mix noise at an SNR into silent audio (its power is zero)")
    noise_power = signal_power / (10.0 ** (snr_db / 10.0))
    noise = np.random.default_rng(seed).standard_normal(samples.shape) * np.sqrt(noise_power)
    return (samples + noise).astype(np.float32)


def trim_silence(
    audio: np.ndarray,
    threshold_db: float = -40.0,
    frame_seconds: float = 0.01,
    sample_rate: int = SAMPLE_RATE,
) -> np.ndarray:
    """Cut leading and trailing frames quieter than ``threshold_db`` below the clip's peak.

    A clip with nothing above the threshold comes back empty.
    """
    samples = np.asarray(audio, dtype=np.float32)
    frame = max(1, int(frame_seconds * sample_rate))
    peak = float(np.max(np.abs(samples))) if samples.size else 0.0
    if peak == 0.0:
        return samples[:0]
    n_frames = -(-samples.size // frame)
    padded = np.zeros(n_frames * frame, dtype=np.float32)
    padded[: samples.size] = samples
    frame_rms = np.sqrt(np.mean(padded.reshape(n_frames, frame) ** 2, axis=1))
    loud = np.flatnonzero(frame_rms >= peak * 10.0 ** (threshold_db / 20.0))
    if loud.size == 0:
        return samples[:0]
    return samples[loud[0] * frame : min(samples.size, (loud[-1] + 1) * frame)]


def pad_silence(
    audio: np.ndarray,
    before_seconds: float,
    after_seconds: float | None = None,
    sample_rate: int = SAMPLE_RATE,
) -> np.ndarray:
    """Add silence before (and after; default: the same length) the clip."""
    after_seconds = before_seconds if after_seconds is None else after_seconds
    before = np.zeros(int(round(before_seconds * sample_rate)), dtype=np.float32)
    after = np.zeros(int(round(after_seconds * sample_rate)), dtype=np.float32)
    return np.concatenate([before, np.asarray(audio, dtype=np.float32), after])


def _read_file(
    file: Path | io.BytesIO, name: str, max_seconds: float, max_samples: int
) -> tuple[np.ndarray, int]:
    """Decode an audio file to mono, refusing non-audio, truncated, over-long and over-large
    files."""
    try:
        with sf.SoundFile(file) as sound:  # opening reads the header only
            rate = _check_rate(sound.samplerate)
            declared_frames = sound.frames
            if declared_frames > max_seconds * rate:
                raise AudioError(
                    f"{name} is {declared_frames / rate:.1f} s long; the limit is "
                    f"{max_seconds:g} s (raise max_seconds to accept it)"
                )
            if sound.channels < 1:
                raise AudioError(f"{name} is corrupt: its header declares no audio channel")
            decoded = declared_frames * sound.channels
            if decoded > max_samples:
                raise AudioError(
                    f"{name} would decode to {decoded:,} samples ({sound.channels} channels at "
                    f"{rate} Hz); the limit is {max_samples:,} (48 kHz stereo for "
                    f"{max_seconds:g} s; raise max_samples to accept it)"
                )
            samples = sound.read(dtype="float64", always_2d=True)
    except sf.LibsndfileError as exc:
        if "format not recognised" not in str(exc).lower():
            raise AudioError(f"{name} is not a readable audio file ({exc})") from exc
        # not a format libsndfile knows (a phone's .m4a/AAC, .mp3 on old builds, .webm...):
        # FFmpeg's decoders through PyAV, under the same limits
        return _read_with_ffmpeg(file, name, max_seconds, max_samples, exc)
    # libsndfile reports the frame count of the header; a shorter read means a cut-off file.
    if samples.shape[0] < declared_frames:
        raise AudioError(
            f"{name} is truncated or corrupt: its header promises {declared_frames} frames "
            f"but only {samples.shape[0]} could be read"
        )
    if _is_wav(file) and _wav_data_is_short(file):
        raise AudioError(f"{name} is truncated: its data chunk is shorter than its header says")
    return samples.mean(axis=1), rate  # a file is always (frames, channels)


def _read_with_ffmpeg(
    file: Path | io.BytesIO,
    name: str,
    max_seconds: float,
    max_samples: int,
    libsndfile_error: Exception,
) -> tuple[np.ndarray, int]:
    """Decode the first audio stream with PyAV (FFmpeg), counting as it decodes: a header can
    lie about the duration, so the limits hold on what is decoded, not only on what is
    declared."""
    try:
        import av
    except ImportError:  # PyAV comes with faster-whisper; without it only libsndfile formats
        raise AudioError(
            f"{name} is not a readable audio file ({libsndfile_error})"
        ) from libsndfile_error
    if isinstance(file, io.BytesIO):
        file.seek(0)
    try:
        with av.open(file if isinstance(file, io.BytesIO) else str(file), "r") as container:
            streams = container.streams.audio
            if not streams:
                raise AudioError(f"{name} holds no audio stream")
            stream = streams[0]
            rate = _check_rate(stream.rate or stream.codec_context.sample_rate or 0)
            if stream.duration and stream.time_base:
                declared = float(stream.duration * stream.time_base)
                if declared > max_seconds:
                    raise AudioError(
                        f"{name} is {declared:.1f} s long; the limit is {max_seconds:g} s "
                        "(raise max_seconds to accept it)"
                    )
            chunks, frames = [], 0
            for frame in container.decode(stream):
                array = frame.to_ndarray()  # (channels, samples) planar or (1, samples*ch)
                channels = len(frame.layout.channels)
                if not frame.format.is_planar:
                    array = array.reshape(-1, channels).T
                frames += array.shape[1]
                if frames > max_seconds * rate:
                    raise AudioError(
                        f"{name} is longer than the limit of {max_seconds:g} s "
                        "(raise max_seconds to accept it)"
                    )
                if frames * channels > max_samples:
                    raise AudioError(
                        f"{name} would decode to more than {max_samples:,} samples "
                        f"({channels} channels at {rate} Hz; raise max_samples to accept it)"
                    )
                if array.dtype == np.uint8:  # 8-bit PCM is unsigned, centred on 128
                    array = (array.astype(np.float64) - 128.0) / 128.0
                chunks.append(_array_to_float(array.T).mean(axis=1))
    except AudioError:
        raise
    except Exception as exc:  # FFmpeg's many error types: all mean "not usable audio"
        # the cause stays libsndfile's error: neither decoder knows the format
        raise AudioError(
            f"{name} is not a readable audio file ({libsndfile_error}; FFmpeg: {exc})"
        ) from libsndfile_error
    if not chunks:
        raise AudioError(f"{name} is empty: its audio stream decodes to no samples")
    return np.concatenate(chunks).astype(np.float64), rate


def _is_wav(file: Path | io.BytesIO) -> bool:
    head = _head_bytes(file, 12)
    return head[:4] == b"RIFF" and head[8:12] == b"WAVE"


def _head_bytes(file: Path | io.BytesIO, count: int) -> bytes:
    if isinstance(file, io.BytesIO):
        return file.getvalue()[:count]
    with open(file, "rb") as handle:
        return handle.read(count)


def _wav_data_is_short(file: Path | io.BytesIO) -> bool:
    """Whether a WAV's ``data`` chunk declares more bytes than the file holds.

    libsndfile silently shortens such files to what is present, so a download or copy that
    was cut off would otherwise pass as a shorter clip.
    """
    data = file.getvalue() if isinstance(file, io.BytesIO) else Path(file).read_bytes()
    position = 12
    while position + 8 <= len(data):
        chunk_id = data[position : position + 4]
        chunk_size = int.from_bytes(data[position + 4 : position + 8], "little")
        if chunk_id == b"data":
            # 0 and 0xFFFFFFFF mark a streamed WAV whose writer never knew the length.
            if chunk_size in (0, 0xFFFFFFFF):
                return False
            return position + 8 + chunk_size > len(data)
        position += 8 + chunk_size + (chunk_size & 1)
    return False


def _array_to_float(array: np.ndarray) -> np.ndarray:
    """Float arrays pass through; int16/int32 PCM is scaled to [-1, 1]; the rest is refused."""
    if np.issubdtype(array.dtype, np.floating):
        return array.astype(np.float64)
    if array.dtype in _PCM_FULL_SCALE:
        return array.astype(np.float64) / _PCM_FULL_SCALE[array.dtype]
    raise AudioError(
        f"audio arrays must be float or int16/int32 PCM, not {array.dtype}: "
        "convert with array.astype(numpy.float32) scaled to [-1, 1]"
    )


def _to_mono(samples: np.ndarray) -> np.ndarray:
    """Average channels of a ``(frames, channels)`` array (or a ``(channels, frames)`` one)."""
    if samples.ndim == 1:
        return samples
    if samples.ndim == 2:
        frames_first = samples.shape[1] <= MAX_CHANNELS or samples.shape[0] > MAX_CHANNELS
        return (samples if frames_first else samples.T).mean(axis=1)
    raise AudioError(f"audio must be 1-D or (frames, channels), got shape {samples.shape}")


def _check_rate(sample_rate: int) -> int:
    if not isinstance(sample_rate, (int, np.integer)) or isinstance(sample_rate, bool):
        raise AudioError(f"sample rate must be an integer number of Hz, got {sample_rate!r}")
    if not MIN_SAMPLE_RATE <= sample_rate <= MAX_SAMPLE_RATE:
        raise AudioError(
            f"sample rate {sample_rate} Hz is outside {MIN_SAMPLE_RATE}-{MAX_SAMPLE_RATE} Hz: "
            "pass the rate the audio was recorded at"
        )
    return int(sample_rate)


def _check_samples(mono: np.ndarray, rate: int, max_seconds: float) -> None:
    if mono.size == 0:
        raise AudioError("the audio is empty (zero samples)")
    if not np.all(np.isfinite(mono)):
        raise AudioError("the audio contains NaN or infinite samples")
    if mono.size > max_seconds * rate:
        raise AudioError(
            f"the audio is {mono.size / rate:.1f} s long; the limit is {max_seconds:g} s "
            "(raise max_seconds to accept it)"
        )
