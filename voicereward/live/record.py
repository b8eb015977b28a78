"""The session folder: everything a live session is given or learns, written as it happens.

Layout of a session folder::

    session.json        the session's training configuration (written once, at creation)
    events.jsonl        append-only log, one JSON object per line, fsync'ed per event:
                        every feedback (transcript, score, reward, episode, step, audio file,
                        whether it was applied, whether the step reached the target: the
                        sign the feedback should have had), every skip and timeout
    events.jsonl.torn   last lines that a crash cut off, moved here when the folder reopens
    audio/NNNNNN.wav    each utterance as the pipeline heard it (16 kHz mono, 16-bit PCM)
    checkpoint.pt       training state: both networks, optimizer, counters, RNG states, the
                        step waiting for feedback, the chart history (``torch.save``; read
                        back with ``weights_only=True``)

Every file is written atomically (a temporary file, fsync, rename: the audio too) or appended
and fsync'ed, so a crash leaves the previous complete version, never a half-written one. A
write that fails (a full disk) raises its ``OSError`` and leaves nothing behind: no
temporary file, no partial event line (the log is cut back to where it was), no utterance
counted. File names are chosen here, never taken from the client.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import threading
from collections.abc import Iterator
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import soundfile as sf
import torch

from voicereward.errors import UserError
from voicereward.files import write_atomic

CONFIG_FILE = "session.json"
EVENTS_FILE = "events.jsonl"
TORN_FILE = "events.jsonl.torn"
CHECKPOINT_FILE = "checkpoint.pt"
AUDIO_DIR = "audio"


class SessionRecord:
    """Reads and writes one session folder (see the module docstring for its layout).

    :param folder: the session folder; created when missing
    """

    def __init__(self, folder: str | os.PathLike) -> None:
        self.folder = Path(folder)
        if self.folder.exists() and not self.folder.is_dir():
            raise UserError(f"session path {self.folder} is a file; give a folder")
        (self.folder / AUDIO_DIR).mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        numbers = [int(p.stem) for p in (self.folder / AUDIO_DIR).glob("*.wav") if p.stem.isdigit()]
        self._next_audio = 1 + max(numbers, default=0)
        self.utterances = len(numbers)
        """How many utterances the folder holds."""
        self._repair_torn_line()

    # -- configuration ----------------------------------------------------------------------

    def load_config(self) -> dict[str, Any] | None:
        """The stored configuration, or None for a new session."""
        path = self.folder / CONFIG_FILE
        if not path.is_file():
            return None
        try:
            return json.loads(path.read_text())
        except json.JSONDecodeError as exc:
            raise UserError(f"{path} is not valid JSON ({exc}); is this a session folder?") from exc

    def save_config(self, config: dict[str, Any]) -> None:
        """Store the configuration (once, when the session is created)."""
        write_atomic(self.folder / CONFIG_FILE, (json.dumps(config, indent=2) + "\n").encode())

    # -- events -----------------------------------------------------------------------------

    def append_event(self, event: dict[str, Any]) -> dict[str, Any]:
        """Append one event, stamped with the wall-clock time, and fsync it; returns it."""
        stamped = {"time": datetime.now(UTC).isoformat(timespec="milliseconds"), **event}
        line = (json.dumps(stamped) + "\n").encode("utf-8")
        path = self.folder / EVENTS_FILE
        with self._lock, open(path, "ab") as file:
            end = file.seek(0, os.SEEK_END)
            try:
                file.write(line)
                file.flush()
                os.fsync(file.fileno())
            except OSError:
                # a full disk: cut off what part of the line got in, so that the log holds
                # only whole events (and this one is not replayed as if it was logged)
                with contextlib.suppress(OSError):
                    os.ftruncate(file.fileno(), end)
                    if end == 0:  # the log it was to start
                        path.unlink()
                raise
        return stamped

    def _repair_torn_line(self) -> None:
        """Cut off a last line that a crash left without its newline, keeping it in
        ``events.jsonl.torn``: the next event would otherwise be glued onto it, and both
        lost to readers. A complete event that lacks only the newline gets it back."""
        path = self.folder / EVENTS_FILE
        if not path.is_file():
            return
        with open(path, "rb+") as file:
            data = file.read()
            if not data or data.endswith(b"\n"):
                return
            start = data.rfind(b"\n") + 1
            torn = data[start:]
            try:
                json.loads(torn)
            except ValueError:  # JSONDecodeError, or bytes that are not even UTF-8
                with open(self.folder / TORN_FILE, "ab") as kept:
                    kept.write(torn + b"\n")
                    kept.flush()
                    os.fsync(kept.fileno())
                file.truncate(start)
            else:
                file.write(b"\n")
            file.flush()
            os.fsync(file.fileno())

    def events(self) -> Iterator[dict[str, Any]]:
        """The logged events in order; a line cut off by a crash (the last one) is skipped."""
        return read_events(self.folder)

    # -- audio ------------------------------------------------------------------------------

    def save_utterance(self, samples: np.ndarray, sample_rate: int) -> str:
        """Store one utterance under the next free number, atomically (16-bit PCM WAV, as
        :func:`voicereward.speech.audio.save_audio` writes); returns its path in the folder.
        When the write fails nothing is left and nothing counted."""
        data = wav_bytes(samples, sample_rate)
        with self._lock:
            number = self._next_audio
            self._next_audio += 1
            self.utterances += 1
        name = f"{AUDIO_DIR}/{number:06d}.wav"
        try:
            write_atomic(self.folder / name, data)
        except BaseException:
            self._forget(number)
            raise
        return name

    def _forget(self, number: int) -> None:
        with self._lock:
            self.utterances -= 1
            if self._next_audio == number + 1:  # no later one: its number is free again
                self._next_audio = number

    def drop_utterance(self, name: str) -> None:
        """Remove an utterance just saved whose event could not be logged."""
        path = self.folder / name
        if path.parent == self.folder / AUDIO_DIR and path.stem.isdigit() and path.is_file():
            path.unlink()
            self._forget(int(path.stem))

    # -- training state ---------------------------------------------------------------------

    def save_checkpoint(self, state: dict[str, Any]) -> None:
        """Atomically replace the training state (tensors and plain Python values only)."""
        buffer = io.BytesIO()
        torch.save(state, buffer)
        write_atomic(self.folder / CHECKPOINT_FILE, buffer.getvalue())

    def load_checkpoint(self) -> dict[str, Any] | None:
        """The last saved training state, or None before the first one."""
        path = self.folder / CHECKPOINT_FILE
        if not path.is_file():
            return None
        try:
            return torch.load(path, weights_only=True)
        except Exception as exc:  # a foreign or damaged file: say which, do not guess
            raise UserError(f"cannot read the training state {path} ({exc})") from exc


def wav_bytes(samples: np.ndarray, sample_rate: int) -> bytes:
    """Mono samples as the bytes of a 16-bit PCM WAV file (clipped to [-1, 1])."""
    buffer = io.BytesIO()
    clipped = np.clip(np.asarray(samples, dtype=np.float64), -1.0, 1.0)
    sf.write(buffer, clipped, sample_rate, subtype="PCM_16", format="WAV")
    return buffer.getvalue()


def read_events(folder: str | os.PathLike) -> Iterator[dict[str, Any]]:
    """The events logged in a session folder, in order, without opening the folder for
    writing (:class:`SessionRecord` repairs a torn last line; this only skips it, and any
    line that is not a JSON object)."""
    path = Path(folder) / EVENTS_FILE
    if not path.is_file():
        return
    with open(path, encoding="utf-8", errors="replace") as file:
        for line in file:
            try:
                event = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(event, dict):
                yield event
