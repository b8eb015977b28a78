"""Loading, validating, resampling and noising audio.

Everything that enters the toolkit as sound goes through :func:`load_audio`, which returns
mono float32 samples at :data:`SAMPLE_RATE` (16 kHz, what every ASR engine here expects) or
raises :class:`AudioError` with a message that says what is wrong with the input. All-silent
audio is valid: it is the speech detector's job to call it "no speech".
"""

from __future__ import annotations

import io
import os
import struct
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

READ_MARGIN = 1 << 20
"""Bytes read beyond what a file's header declares (its chunk headers, metadata after the
audio): a file is read through a window that ends this far past its declared audio, so that
trailing bytes, however many, are never read."""

MAX_BYTES_PER_SAMPLE = 8
"""No encoding takes more than this per sample (64-bit float PCM): a file whose header does
not declare its length (FLAC, Ogg, a phone's .m4a...) is read through a window of
``max_samples`` x this plus :data:`READ_MARGIN` bytes."""

MAX_WAV_CHUNKS = 1000
"""Chunk headers walked to find a WAV's ``data`` chunk (each is 8 bytes, the rest skipped)."""

MAX_OGG_PAGES = 100_000
"""Page headers walked to find where an Ogg file's pages end (an hour of Vorbis is ~30,000)."""

AudioSource = str | os.PathLike | bytes | bytearray | memoryview | np.ndarray | io.IOBase
"""What :func:`load_audio` accepts: a path, the bytes of an audio file, a binary file object
opened for reading, or an array."""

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
        PyAV, under the same limits), the raw bytes of such a file, a binary file object
        holding one (read from its current position), or a numpy array of samples, shaped
        ``(frames,)`` or ``(frames, channels)``, float or int16/int32 PCM. A file is read
        no further than its header declares (plus :data:`READ_MARGIN`): bytes after its
        audio cost neither time nor memory.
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
        file = io.BytesIO(source)
        mono, rate = _read_file(file, "the audio bytes", max_seconds, max_samples)
    elif isinstance(source, (str, os.PathLike)):
        path = Path(source)
        if not path.is_file():
            what = "is not a file" if path.exists() else "not found"
            raise AudioError(f"audio file {what}: {path}")
        try:
            with open(path, "rb") as handle:
                mono, rate = _read_file(handle, str(path), max_seconds, max_samples)
        except OSError as exc:
            raise AudioError(f"cannot read {path}: {exc.strerror or exc}") from exc
    elif _is_binary_reader(source):
        name = f"the audio file {getattr(source, 'name', '')}".rstrip()
        mono, rate = _read_file(source, name, max_seconds, max_samples)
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
    """Write mono audio as a 16-bit PCM WAV file (byte-for-byte deterministic), atomically:
    a full disk or a crash leaves the old file or none, never a torn one (the ``OSError``
    is raised)."""
    from voicereward.files import write_atomic

    clipped = np.clip(np.asarray(samples, dtype=np.float64), -1.0, 1.0)
    buffer = io.BytesIO()
    sf.write(buffer, clipped, sample_rate, subtype="PCM_16", format="WAV")
    write_atomic(path, buffer.getvalue(), durable=False)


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


def _is_binary_reader(source: object) -> bool:
    """A file object that reads bytes (``open(path, "rb")``, ``io.BytesIO``, an upload)."""
    return callable(getattr(source, "read", None)) and not isinstance(source, io.TextIOBase)


class _Window(io.RawIOBase):
    """A read-only view of ``file`` from its current position to at most ``limit`` bytes
    further, counting what is read: the decoders see a file that ends there, so that bytes
    after the audio a header declares are never read, whatever the decoder does (libsndfile
    parses chunks after a WAV's data, Ogg looks for its last page from the end)."""

    def __init__(self, file, limit: int):
        super().__init__()
        self._file = file
        self._start = file.tell()
        self._size = max(0, file.seek(0, os.SEEK_END) - self._start)
        file.seek(self._start)
        self._position = 0
        self.limit = limit
        self.bytes_read = 0

    @property
    def size(self) -> int:
        """The length the decoders see: the file's, cut at :attr:`limit`."""
        return min(self._size, self.limit)

    def readable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return True

    def tell(self) -> int:
        return self._position

    def seek(self, offset: int, whence: int = os.SEEK_SET) -> int:
        base = {os.SEEK_SET: 0, os.SEEK_CUR: self._position, os.SEEK_END: self.size}[whence]
        self._position = max(0, base + offset)
        return self._position

    def readinto(self, buffer) -> int:
        count = max(0, min(len(buffer), self.size - self._position))
        if count == 0:
            return 0
        self._file.seek(self._start + self._position)
        data = self._file.read(count)
        view = memoryview(buffer).cast("B")
        view[: len(data)] = data
        self._position += len(data)
        self.bytes_read += len(data)
        return len(data)

    def read(self, size: int = -1) -> bytes:
        size = self.size - self._position if size is None or size < 0 else size
        buffer = bytearray(max(0, min(size, self.size - self._position)))
        return bytes(buffer[: self.readinto(buffer)])

    def head(self, count: int, at: int = 0) -> bytes:
        """``count`` bytes at ``at``, leaving the position where it was."""
        position = self._position
        self.seek(at)
        data = self.read(count)
        self._position = position
        return data


def _open_window(file, name: str, max_samples: int) -> tuple[_Window, int | None]:
    """The window a file is decoded through (:class:`_Window`), and where a WAV's ``data``
    chunk declares its audio ends (None: not a WAV, or one whose length is not declared).

    A WAV declares its audio's length in its ``data`` chunk: the window ends
    :data:`READ_MARGIN` after it. Other files are windowed by what ``max_samples`` could
    take in any encoding. A file object that cannot seek is read up to the window first."""
    general = max_samples * MAX_BYTES_PER_SAMPLE + READ_MARGIN
    seekable = getattr(file, "seekable", None)
    try:
        if not (callable(seekable) and seekable()):
            file = io.BytesIO(file.read(general + 1))
        window = _Window(file, general)
    except (OSError, ValueError) as exc:
        raise AudioError(f"cannot read {name}: {exc}") from exc
    data_end = _wav_data_end(window)
    if data_end is not None:  # past the general window, it is too long anyway
        window.limit = min(data_end, general) + READ_MARGIN
        return window, data_end
    ogg_end = _ogg_end(window)
    if ogg_end is not None:  # an Ogg stream is its pages: what follows them is not audio
        window.limit = ogg_end
        return window, None
    segment_end = _matroska_segment_end(window)
    if segment_end is not None:
        window.limit = min(segment_end, general) + READ_MARGIN
    return window, None


def _read_file(file, name: str, max_seconds: float, max_samples: int) -> tuple[np.ndarray, int]:
    """Decode an audio file (a binary file object) to mono, refusing non-audio, truncated,
    over-long and over-large files; read no further than :func:`_open_window` allows."""
    file, data_end = _open_window(file, name, max_samples)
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
    if data_end is not None and data_end > file.size:
        raise AudioError(f"{name} is truncated: its data chunk is shorter than its header says")
    return samples.mean(axis=1), rate  # a file is always (frames, channels)


def _read_with_ffmpeg(
    file: _Window,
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
    file.seek(0)
    try:
        with av.open(file, "r") as container:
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


def _wav_data_end(file: _Window) -> int | None:
    """Where a WAV's ``data`` chunk says its audio ends, walking the chunk headers (8 bytes
    each, at most :data:`MAX_WAV_CHUNKS`) and skipping the chunks; None when ``file`` is not
    a WAV or its data chunk does not declare a length.

    An end past the end of the file is a cut-off file: libsndfile silently shortens such
    files to what is present, so a download or copy that was cut off would otherwise pass as
    a shorter clip.
    """
    head = file.head(12)
    if head[:4] != b"RIFF" or head[8:12] != b"WAVE":
        return None
    position = 12
    for _ in range(MAX_WAV_CHUNKS):
        header = file.head(8, position)
        if len(header) < 8:
            return None
        chunk_id, chunk_size = header[:4], struct.unpack("<I", header[4:])[0]
        if chunk_id == b"data":
            # 0 and 0xFFFFFFFF mark a streamed WAV whose writer never knew the length.
            return None if chunk_size in (0, 0xFFFFFFFF) else position + 8 + chunk_size
        position += 8 + chunk_size + (chunk_size & 1)
    return None


def _ogg_end(file: _Window) -> int | None:
    """Where the pages of an Ogg file (Vorbis, Opus, FLAC in Ogg) end, walking their headers
    (each declares its length; at most :data:`MAX_OGG_PAGES`); None when ``file`` is not Ogg
    or has more pages than that."""
    position = pages = 0
    while pages < MAX_OGG_PAGES:
        header = file.head(27 + 255, position)
        if len(header) < 27 or header[:4] != b"OggS":
            break
        segments = header[26]
        if len(header) < 27 + segments:
            break
        position += 27 + segments + sum(header[27 : 27 + segments])
        pages += 1
    else:
        return None
    return position if pages else None


def _matroska_segment_end(file: _Window) -> int | None:
    """Where a Matroska/WebM file's Segment says it ends; None when ``file`` is not Matroska
    or its Segment's size is unknown (a live recording, as a browser's MediaRecorder
    writes)."""
    head = file.head(4)
    if head != b"\x1a\x45\xdf\xa3":
        return None
    header_size = _ebml_size(file.head(8, 4))
    if header_size is None:
        return None
    size_at = 4 + header_size[1] + header_size[0]
    if file.head(4, size_at) != b"\x18\x53\x80\x67":
        return None
    segment_size = _ebml_size(file.head(8, size_at + 4))
    if segment_size is None:
        return None
    size, length = segment_size
    if size == (1 << (7 * length)) - 1:  # all ones: unknown size
        return None
    return size_at + 4 + length + size


def _ebml_size(data: bytes) -> tuple[int, int] | None:
    """An EBML variable-length size at the start of ``data``: (value, bytes it takes)."""
    if not data or data[0] == 0:
        return None
    length = 9 - data[0].bit_length()
    if len(data) < length:
        return None
    value = data[0] & ((1 << (8 - length)) - 1)
    for byte in data[1:length]:
        value = (value << 8) | byte
    return value, length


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
