"""load_audio reads no further than a file's header declares (plus READ_MARGIN): a short clip
followed by gigabytes of trailing bytes (a sparse file here, so the test costs nothing) is
read in kilobytes, from a path or from a file object, in every format it accepts."""

from __future__ import annotations

import io
import os

import numpy as np
import pytest
import soundfile as sf

from voicereward.speech.audio import (
    MAX_BYTES_PER_SAMPLE,
    READ_MARGIN,
    SAMPLE_RATE,
    AudioError,
    load_audio,
)

TRAILING = 1_500_000_000  # the 1.5 GB, as a hole in a sparse file
BOUND = READ_MARGIN + 256 * 1024  # what a 1 s clip and its headers may cost to read


class CountingReader(io.RawIOBase):
    """A binary file object that counts the bytes read through it."""

    def __init__(self, file):
        self.file, self.bytes_read = file, 0

    def readable(self):
        return True

    def seekable(self):
        return True

    def seek(self, offset, whence=os.SEEK_SET):
        return self.file.seek(offset, whence)

    def tell(self):
        return self.file.tell()

    def readinto(self, buffer):
        data = self.file.read(len(buffer))
        memoryview(buffer).cast("B")[: len(data)] = data
        self.bytes_read += len(data)
        return len(data)


def tone(seconds: float = 1.0, rate: int = SAMPLE_RATE) -> np.ndarray:
    return (0.3 * np.sin(2 * np.pi * 440 * np.arange(int(seconds * rate)) / rate)).astype(
        np.float32
    )


def write_clip(path, file_format: str, subtype: str | None = None) -> None:
    sf.write(str(path), tone(), SAMPLE_RATE, format=file_format, subtype=subtype)


def write_ffmpeg_clip(path, container: str, codec: str, rate: int) -> None:
    av = pytest.importorskip("av")
    if codec not in av.codecs_available:
        pytest.skip(f"this FFmpeg build has no {codec} encoder")
    with av.open(str(path), "w", format=container) as out:
        stream = out.add_stream(codec, rate=rate)
        stream.layout = "mono"
        samples = tone(1.0, rate)
        fmt = "fltp" if codec == "aac" else "flt"
        frame = av.AudioFrame.from_ndarray(samples.reshape(1, -1), format=fmt, layout="mono")
        frame.rate = rate
        for packet in stream.encode(frame):
            out.mux(packet)
        for packet in stream.encode(None):
            out.mux(packet)


def add_trailing_hole(path, count: int = TRAILING) -> int:
    """Extend ``path`` by ``count`` zero bytes without writing them; its audio's size."""
    size = os.path.getsize(path)
    os.truncate(path, size + count)
    return size


def bytes_read_by_this_process() -> int | None:
    try:
        with open("/proc/self/io") as io_file:
            for line in io_file:
                if line.startswith("rchar:"):
                    return int(line.split()[1])
    except OSError:
        pass
    return None


CLIPS = {
    "wav": lambda path: write_clip(path, "WAV", "PCM_16"),
    "wav-float": lambda path: write_clip(path, "WAV", "FLOAT"),
    "flac": lambda path: write_clip(path, "FLAC"),
    "ogg-vorbis": lambda path: write_clip(path, "OGG", "VORBIS"),
    "ogg-opus": lambda path: write_clip(path, "OGG", "OPUS"),
    "aiff": lambda path: write_clip(path, "AIFF", "PCM_16"),
    "m4a": lambda path: write_ffmpeg_clip(path, "mp4", "aac", SAMPLE_RATE),
    "webm": lambda path: write_ffmpeg_clip(path, "webm", "libopus", 48000),
}


@pytest.mark.parametrize("kind", list(CLIPS))
def test_trailing_bytes_are_not_read_from_a_file_object(tmp_path, kind):
    path = tmp_path / f"clip.{kind}"
    CLIPS[kind](path)
    expected = load_audio(path)
    add_trailing_hole(path)
    with open(path, "rb") as handle:
        counting = CountingReader(handle)
        samples = load_audio(counting)
    assert counting.bytes_read < BOUND, f"{kind}: read {counting.bytes_read:,} bytes"
    np.testing.assert_array_equal(samples, expected)


@pytest.mark.parametrize("kind", ["wav", "flac", "ogg-vorbis", "m4a"])
def test_trailing_bytes_are_not_read_from_a_path(tmp_path, kind):
    before = bytes_read_by_this_process()
    if before is None:
        pytest.skip("needs /proc/self/io to count the bytes read")
    path = tmp_path / f"clip.{kind}"
    CLIPS[kind](path)
    add_trailing_hole(path)
    before = bytes_read_by_this_process()
    samples = load_audio(path)
    read = bytes_read_by_this_process() - before
    assert read < BOUND + 1_000_000, f"{kind}: read {read:,} bytes"  # + imports, /proc reads
    assert samples.shape == (SAMPLE_RATE,) or kind == "m4a"  # AAC pads its first frame


def test_a_cut_off_wav_is_still_refused_and_trailing_bytes_hide_no_truncation(tmp_path):
    path = tmp_path / "clip.wav"
    write_clip(path, "WAV", "PCM_16")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(AudioError, match="truncated"):
        load_audio(path)
    with open(path, "rb") as handle, pytest.raises(AudioError, match="truncated"):
        load_audio(handle)


def test_a_wav_whose_data_chunk_declares_no_length_reads_within_the_decoding_budget():
    buffer = io.BytesIO()
    sf.write(buffer, tone(), SAMPLE_RATE, format="WAV", subtype="PCM_16")
    data = bytearray(buffer.getvalue())
    at = data.index(b"data")
    data[at + 4 : at + 8] = b"\xff\xff\xff\xff"  # a streamed WAV: length unknown
    counting = CountingReader(io.BytesIO(bytes(data) + bytes(50_000_000)))
    with pytest.raises(AudioError, match="long|decode"):  # the zeros count as audio
        load_audio(counting, max_seconds=1.5)
    assert counting.bytes_read <= int(1.5 * 2 * 48000) * MAX_BYTES_PER_SAMPLE + READ_MARGIN


def test_a_file_object_that_cannot_seek_is_read_only_up_to_the_budget():
    buffer = io.BytesIO()
    sf.write(buffer, tone(), SAMPLE_RATE, format="WAV", subtype="PCM_16")

    class Stream(io.RawIOBase):  # an upload or a pipe: read only
        def __init__(self, data):
            self.data, self.position = data, 0

        def readable(self):
            return True

        def readinto(self, target):
            chunk = self.data[self.position : self.position + len(target)]
            memoryview(target).cast("B")[: len(chunk)] = chunk
            self.position += len(chunk)
            return len(chunk)

    stream = Stream(buffer.getvalue() + bytes(60_000_000))
    samples = load_audio(stream, max_seconds=2.0)
    assert samples.shape == (SAMPLE_RATE,)
    assert stream.position <= int(2.0 * 2 * 48000) * MAX_BYTES_PER_SAMPLE + READ_MARGIN + 1


def test_text_files_and_other_objects_are_still_refused(tmp_path):
    path = tmp_path / "notes.txt"
    path.write_text("not audio")
    with open(path) as text, pytest.raises(AudioError, match="cannot read audio from"):
        load_audio(text)
    with open(path, "rb") as handle, pytest.raises(AudioError, match="not a readable"):
        load_audio(handle)
