"""``voicereward record``: speak labelled phrases into the microphone, one clip per phrase,
as a manifest that ``voicereward eval --manifest`` measures the pipeline on.

A small local page (``static/record.html``, the live page's recorder worklet) shows one
phrase at a time with the sign it should be said with; each recording is posted to this
server, which checks it (:func:`voicereward.speech.audio.load_audio`: not audio, too long,
too large to decode; silent or too short), stores it as ``clips/NNNN.wav`` (16 kHz mono,
16-bit PCM) and rewrites ``manifest.csv`` atomically (columns ``path,text,label,voice,
condition``; voice ``me``, condition ``mic``). The text and label of a clip are the phrase's,
taken from the server's list by index, and its file name is chosen here: nothing the client
sends names a file or a label.

Resuming: a phrase counts as recorded when the manifest has a row of its text and label whose
audio file exists, so a rerun on the same folder goes on with the phrases not recorded yet
(rows of other phrases are kept as they are).

Routes, behind the checks of :mod:`voicereward.live.access` (Host, Origin, token off
loopback) as the live page's are:

- ``GET /``: the page; ``GET /api/state``: the phrase to record and the progress
- ``POST /api/clip?phrase=N``: the body is the recording of phrase ``N`` (WAV, or any file
  :func:`~voicereward.speech.audio.load_audio` reads)
- ``POST /api/skip?phrase=N``: record phrase ``N`` later (it comes back after the others)
- ``POST /api/undo``: drop the last clip recorded by this server (its phrase is asked again)
"""

from __future__ import annotations

import csv
import io
import os
import re
import threading
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import soundfile as sf
from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.requests import ClientDisconnect, Request
from starlette.responses import FileResponse, JSONResponse, Response
from starlette.routing import Route

from voicereward.errors import UserError
from voicereward.files import write_atomic
from voicereward.live.access import AccessPolicy
from voicereward.live.server import (
    MAX_CONCURRENT_UPLOADS,
    MAX_UPLOAD_BYTES,
    STATIC_DIR,
    UploadNotAudio,
    UploadsBusy,
    UploadSlots,
    UploadTooLarge,
    check_upload,
    local_app,
    read_upload,
    run_app,
    write_failure,
)
from voicereward.speech.audio import SAMPLE_RATE, AudioError, load_audio

MANIFEST_FILE = "manifest.csv"
CLIPS_DIR = "clips"
MANIFEST_COLUMNS = ("path", "text", "label", "voice", "condition")
"""The columns of :func:`voicereward.reward.evaluation.read_manifest` (not imported from
there at load: that module loads the calibration code; its manifest reading is imported when
a folder is opened)."""
VOICE = "me"
CONDITION = "mic"

MAX_CLIP_SECONDS = 10.0
"""Longer recordings are refused (a feedback phrase takes one to three seconds)."""
MIN_CLIP_SECONDS = 0.3
SILENT_PEAK = 1e-3
"""A recording whose loudest sample is below this (-60 dBFS) is a muted microphone."""

_CLIP_NAME = re.compile(rf"{CLIPS_DIR}/(\d+)\.wav")


class NotAccepted(UserError):
    """A request for a phrase that is not the one to record (answer 409)."""


@dataclass(frozen=True)
class Prompt:
    """A phrase to record and the sign it carries (+1 praise, -1 criticism)."""

    text: str
    label: int


def read_prompts(path: str | os.PathLike | None = None) -> list[Prompt]:
    """The phrases of a CSV with columns ``text,label`` (label 1 or -1, or positive/negative;
    other columns are ignored), read by :func:`voicereward.corpora.load_labelled_texts`: every
    problem is reported with its line number. ``None``: the dataset's 100 phrases, in order."""
    from voicereward.corpora import load_labelled_texts

    return [Prompt(text, label) for text, label in load_labelled_texts(path)]


def dataset_prompts() -> list[Prompt]:
    """The feedback-phrase dataset's 100 phrases, in its order."""
    return read_prompts(None)


def _label_of(value: str) -> int | None:
    try:
        number = float(value)
    except ValueError:
        return None
    return int(number) if number in (1.0, -1.0) else None


class ClipFolder:
    """The clips of one speaker: ``manifest.csv`` and ``clips/`` in ``folder``.

    :param folder: created when missing; an existing one is resumed
    :param prompts: the phrases to record, in order
    :param max_seconds: longest recording accepted
    """

    def __init__(
        self,
        folder: str | os.PathLike,
        prompts: list[Prompt],
        max_seconds: float = MAX_CLIP_SECONDS,
    ) -> None:
        self.folder = Path(folder)
        if self.folder.exists() and not self.folder.is_dir():
            raise UserError(f"{self.folder} is a file; give a folder for the recordings")
        if not prompts:
            raise UserError("no phrase to record")
        self.prompts = list(prompts)
        self.max_seconds = max_seconds
        self.manifest = self.folder / MANIFEST_FILE
        self.fields, self.rows = self._read_rows()
        (self.folder / CLIPS_DIR).mkdir(parents=True, exist_ok=True)
        numbers = [int(p.stem) for p in (self.folder / CLIPS_DIR).glob("*.wav") if p.stem.isdigit()]
        self._next_clip = 1 + max(numbers, default=0)
        self._lock = threading.Lock()
        self._skipped: set[int] = set()
        self._added: list[dict[str, str]] = []  # this run's clips, for undo

    def _read_rows(self) -> tuple[list[str], list[dict[str, str]]]:
        """The existing manifest's columns and rows (none yet: the five columns, no rows)."""
        if not self.manifest.exists():
            return list(MANIFEST_COLUMNS), []
        from voicereward.reward.evaluation import read_manifest_table

        try:
            fields, missing, rows = read_manifest_table(self.manifest)
        except (UnicodeDecodeError, csv.Error, OSError) as exc:
            raise UserError(
                f"cannot read {self.manifest} ({exc}); give another --out folder"
            ) from exc
        if missing:
            raise UserError(
                f"{self.manifest} exists and is not a manifest (its header {fields} "
                f"lacks {missing}); give another --out folder"
            )
        return fields, rows

    # -- which phrase ------------------------------------------------------------------------

    def recorded(self) -> list[bool]:
        """Per phrase, whether the manifest holds a clip of it (rows whose audio exists)."""
        available = Counter(
            (row["text"], _label_of(row["label"]))
            for row in self.rows
            if row["path"] and (self.folder / row["path"]).is_file()
        )
        done = []
        for prompt in self.prompts:
            key = (prompt.text, prompt.label)
            done.append(available[key] > 0)
            available[key] -= 1
        return done

    def _current(self, recorded: list[bool]) -> int | None:
        left = [i for i, done in enumerate(recorded) if not done]
        if not left:
            return None
        waiting = [i for i in left if i not in self._skipped]
        if not waiting:  # every phrase left was skipped: ask them again
            self._skipped.clear()
            waiting = left
        return waiting[0]

    def state(self) -> dict[str, Any]:
        """What the page shows: the phrase to record, the progress, the last clip."""
        with self._lock:
            recorded = self.recorded()
            index = self._current(recorded)
            last = self._added[-1] if self._added else None
            return {
                "total": len(self.prompts),
                "recorded": sum(recorded),
                "phrase": None
                if index is None
                else {
                    "index": index,
                    "text": self.prompts[index].text,
                    "label": self.prompts[index].label,
                },
                "last": None if last is None else {k: last[k] for k in ("path", "text", "label")},
                "can_undo": bool(self._added),
                "max_seconds": self.max_seconds,
            }

    def _admit(self, index: int) -> None:
        """Refuse a request about any phrase but the one to record now (under the lock)."""
        current = self._current(self.recorded())
        if current is None:
            raise NotAccepted("every phrase is recorded; nothing was stored")
        if index != current:
            raise NotAccepted(
                f"phrase {index} is not the one to record now (that is phrase {current}); "
                "nothing was stored"
            )

    # -- changes -----------------------------------------------------------------------------

    def add(self, index: int, audio: bytes) -> dict[str, Any]:
        """Check and store the recording of phrase ``index``; returns the new state.

        :raises NotAccepted: ``index`` is not the phrase to record now
        :raises AudioError: not usable audio, too long, too short or silent
        """
        with self._lock:
            self._admit(index)
        samples = _checked(audio, self.max_seconds)
        with self._lock:
            self._admit(index)  # another upload may have recorded it meanwhile
            name = f"{CLIPS_DIR}/{self._next_clip:04d}.wav"
            self._next_clip += 1
            write_atomic(self.folder / name, _wav_bytes(samples))
            prompt = self.prompts[index]
            row = dict.fromkeys(self.fields, "") | {
                "path": name,
                "text": prompt.text,
                "label": str(prompt.label),
                "voice": VOICE,
                "condition": CONDITION,
            }
            self.rows.append(row)
            try:
                self._write_manifest()
            except OSError:  # a full disk: the manifest is as it was; so is the folder
                self.rows.pop()
                (self.folder / name).unlink(missing_ok=True)
                raise
            self._added.append(row)
        return self.state()

    def admit(self, index: int) -> None:
        """Refuse (:class:`NotAccepted`) a recording of any phrase but the one to record now:
        what the server checks before it reads the recording."""
        with self._lock:
            self._admit(index)

    def skip(self, index: int) -> dict[str, Any]:
        """Leave phrase ``index`` for later; returns the new state."""
        with self._lock:
            self._admit(index)
            self._skipped.add(index)
        return self.state()

    def undo(self) -> dict[str, Any]:
        """Drop the last clip this server stored (row and file); returns the new state."""
        with self._lock:
            if not self._added:
                raise NotAccepted("no clip recorded here since the server started to undo")
            row = self._added[-1]
            kept = [r for r in self.rows if r is not row]
            rows, self.rows = self.rows, kept
            try:
                self._write_manifest()
            except OSError:  # a full disk: nothing changed
                self.rows = rows
                raise
            self._added.pop()
            if _CLIP_NAME.fullmatch(row["path"]):  # a name chosen here, never another file
                (self.folder / row["path"]).unlink(missing_ok=True)
            self._skipped.clear()
        return self.state()

    def _write_manifest(self) -> None:
        buffer = io.StringIO()
        writer = csv.DictWriter(
            buffer, fieldnames=self.fields, extrasaction="ignore", lineterminator="\n"
        )
        writer.writeheader()
        writer.writerows(self.rows)
        write_atomic(self.manifest, buffer.getvalue())


def _checked(audio: bytes, max_seconds: float) -> np.ndarray:
    """The recording as 16 kHz samples, refused when it is no usable clip."""
    try:
        samples = load_audio(audio, max_seconds=max_seconds)
    except AudioError as exc:
        reason = getattr(exc.__cause__, "error_string", None)  # libsndfile's own words
        if reason is None:
            raise
        raise AudioError(
            f"the upload is not audio ({reason.rstrip('.')}): record with the button"
        ) from exc
    if samples.size < MIN_CLIP_SECONDS * SAMPLE_RATE:
        raise AudioError(
            f"the recording is {samples.size / SAMPLE_RATE:.2f} s long: press record, say "
            "the phrase, then stop"
        )
    if float(np.max(np.abs(samples))) < SILENT_PEAK:
        raise AudioError(
            "the recording is silent: is the microphone muted, or another one chosen in the "
            "browser's settings?"
        )
    return samples


def _wav_bytes(samples: np.ndarray) -> bytes:
    """16-bit PCM mono WAV at 16 kHz, as :func:`voicereward.speech.audio.save_audio` writes."""
    buffer = io.BytesIO()
    clipped = np.clip(np.asarray(samples, dtype=np.float64), -1.0, 1.0)
    sf.write(buffer, clipped, SAMPLE_RATE, subtype="PCM_16", format="WAV")
    return buffer.getvalue()


def _error(message: str, status: int) -> JSONResponse:
    return JSONResponse({"error": message}, status_code=status)


def _phrase_of(request: Request) -> int:
    try:
        return int(request.query_params["phrase"])
    except (KeyError, ValueError) as exc:
        raise UserError("the request needs ?phrase=<the phrase's number>") from exc


def create_record_app(
    clips: ClipFolder,
    access: AccessPolicy | None = None,
    max_upload_bytes: int = MAX_UPLOAD_BYTES,
    max_uploads: int = MAX_CONCURRENT_UPLOADS,
) -> Starlette:
    """The recording page's app over ``clips``.

    :param access: who may use it (default: a server on 127.0.0.1, no token)
    :param max_uploads: recordings read and decoded at once; more are refused with 429
    """
    slots = UploadSlots(max_uploads)

    async def page(request: Request) -> Response:
        return FileResponse(STATIC_DIR / "record.html")

    async def state(request: Request) -> Response:
        data = await run_in_threadpool(clips.state)
        return JSONResponse(data, headers={"Cache-Control": "no-store"})

    async def clip(request: Request) -> Response:
        # judged on its headers (type, size, phrase) before its body is read
        try:
            index = _phrase_of(request)
            check_upload(request, max_upload_bytes)
            clips.admit(index)
            async with slots.slot():
                body = await read_upload(request, max_upload_bytes)
                return JSONResponse(await run_in_threadpool(clips.add, index, body))
        except UploadsBusy as exc:
            return JSONResponse({"error": str(exc)}, status_code=429, headers={"Retry-After": "1"})
        except UploadNotAudio as exc:
            return _error(str(exc), 415)
        except UploadTooLarge as exc:
            return _error(str(exc), 413)
        except NotAccepted as exc:
            return _error(str(exc), 409)
        except UserError as exc:  # AudioError included
            return _error(f"not saved: {exc}", 400)
        except ClientDisconnect:
            return Response(status_code=400)
        except OSError as exc:  # a full disk
            return write_failure(exc)

    async def skip(request: Request) -> Response:
        try:
            return JSONResponse(await run_in_threadpool(clips.skip, _phrase_of(request)))
        except NotAccepted as exc:
            return _error(str(exc), 409)
        except UserError as exc:
            return _error(str(exc), 400)

    async def undo(request: Request) -> Response:
        try:
            return JSONResponse(await run_in_threadpool(clips.undo))
        except NotAccepted as exc:
            return _error(str(exc), 409)
        except OSError as exc:
            return write_failure(exc)

    return local_app(
        [
            Route("/", page),
            Route("/api/state", state),
            Route("/api/clip", clip, methods=["POST"]),
            Route("/api/skip", skip, methods=["POST"]),
            Route("/api/undo", undo, methods=["POST"]),
        ],
        access,
    )


def serve(
    clips: ClipFolder,
    host: str = "127.0.0.1",
    port: int = 8000,
    access: AccessPolicy | None = None,
) -> None:
    """Serve the recording page with uvicorn until Ctrl+C (every clip is already saved).

    :param access: default :meth:`AccessPolicy.for_host` (a random token off loopback)
    """
    access = access or AccessPolicy.for_host(host)
    run_app(create_record_app(clips, access=access), host, port)
