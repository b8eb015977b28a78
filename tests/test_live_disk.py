"""A full disk during a live session (issue 33): an upload or a skip is answered with a JSON
error (507) and leaves nothing behind (no empty WAV, no partial event line), the training
thread stalls instead of dying when it cannot save its state, and goes on, losing nothing,
within seconds of space returning.

The session folder lies on a small tmpfs that the test fills up, where it may mount one (as
root); elsewhere the disk "fills up" by every fsync failing with ENOSPC (the live page fsyncs
every file it writes, so each write then fails as on a full disk).
"""

from __future__ import annotations

import errno
import os
import shutil
import subprocess
import time
from pathlib import Path

import pytest
import torch
from live_helpers import LOCAL_URL, SMALL, ScriptedListener, wait_for, wav_bytes
from starlette.testclient import TestClient

from voicereward.live.record import SessionRecord
from voicereward.live.server import create_app
from voicereward.live.session import LiveOptions, LiveSession


class Disk:
    """A folder whose disk can be filled up and emptied again."""

    def __init__(self, folder: Path, monkeypatch: pytest.MonkeyPatch, mounted: bool) -> None:
        self.folder, self.mounted, self._monkeypatch = folder, mounted, monkeypatch
        self._filler = folder / "filler"

    def fill(self) -> None:
        if self.mounted:
            with open(self._filler, "wb") as file:
                try:
                    while True:
                        file.write(b"\0" * 65536)
                        file.flush()
                except OSError as exc:
                    assert exc.errno == errno.ENOSPC
                try:  # the last bytes a smaller write still fits
                    while True:
                        os.write(file.fileno(), b"\0" * 512)
                except OSError:
                    pass
        else:
            real_fsync = os.fsync

            def full(fd):
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

            self._real_fsync = real_fsync
            self._monkeypatch.setattr(os, "fsync", full)

    def free(self) -> None:
        if self.mounted:
            self._filler.unlink(missing_ok=True)
        else:
            self._monkeypatch.setattr(os, "fsync", self._real_fsync)


@pytest.fixture
def disk(tmp_path, monkeypatch):
    folder = tmp_path / "disk"
    folder.mkdir()
    mounted = False
    if os.geteuid() == 0 and shutil.which("mount"):
        mounted = (
            subprocess.run(
                ["mount", "-t", "tmpfs", "-o", "size=16m", "tmpfs", str(folder)],
                capture_output=True,
            ).returncode
            == 0
        )
    try:
        yield Disk(folder, monkeypatch, mounted)
    finally:
        if mounted:
            subprocess.run(["umount", "-l", str(folder)], check=False)


def files_of(folder: Path) -> dict[str, int]:
    return {
        str(p.relative_to(folder)): p.stat().st_size
        for p in folder.rglob("*")
        if p.is_file() and p.name != "filler"
    }


def test_an_upload_on_a_full_disk_is_a_json_507_and_leaves_nothing(disk):
    folder = disk.folder / "session"
    listener = ScriptedListener()
    session = LiveSession(str(folder), listener, SMALL, LiveOptions(wait_seconds=0))
    with TestClient(create_app(session), base_url=LOCAL_URL) as client:
        step = wait_for(lambda: client.get("/api/state").json()["waiting"])["step"]
        before = files_of(folder)
        disk.fill()
        try:
            answer = client.post(f"/api/feedback?step={step}", content=wav_bytes())
            assert answer.status_code == 507
            assert "disk is full" in answer.json()["error"]
            skipped = client.post(f"/api/skip?step={step}")
            assert skipped.status_code == 507 and "disk is full" in skipped.json()["error"]
            # nothing torn, nothing new: no empty WAV, no temporary file, no event line
            assert files_of(folder) == before
            state = client.get("/api/state").json()
            assert state["waiting"]["step"] == step and state["feedback_applied"] == 0
        finally:
            disk.free()
        answer = client.post(f"/api/feedback?step={step}", content=wav_bytes())
        assert answer.status_code == 200 and answer.json()["applied"]
        wait_for(lambda: client.get("/api/state").json()["feedback_applied"] == 1)
    events = list(SessionRecord(folder).events())
    assert [e["type"] for e in events] == ["feedback"] and events[0]["audio"] == "audio/000001.wav"
    assert sorted(p.name for p in (folder / "audio").iterdir()) == ["000001.wav"]


def test_a_write_that_fails_otherwise_is_a_json_500(tmp_path, monkeypatch):
    session = LiveSession(str(tmp_path), ScriptedListener(), SMALL, LiveOptions(wait_seconds=0))

    def refused(*args, **kwargs):
        raise PermissionError(errno.EACCES, "Permission denied")

    monkeypatch.setattr(session.record, "save_utterance", refused)
    with TestClient(create_app(session), base_url=LOCAL_URL) as client:
        step = wait_for(lambda: client.get("/api/state").json()["waiting"])["step"]
        answer = client.post(f"/api/feedback?step={step}", content=wav_bytes())
        assert answer.status_code == 500
        assert "Permission denied" in answer.json()["error"]
        assert client.get("/api/state").json()["waiting"]["step"] == step


def test_training_stalls_on_a_full_disk_and_goes_on_when_space_returns(disk):
    folder = disk.folder / "session"
    config = SMALL | {"voice_feedbacks": 0, "episodes": 1_000_000}  # trains without waiting
    options = LiveOptions(wait_seconds=0, checkpoint_seconds=0.05, eval_seconds=3600)
    session = LiveSession(str(folder), ScriptedListener(), config, options)
    session.start()
    try:
        wait_for(lambda: session.snapshot()["steps"] > 50)
        disk.fill()
        try:
            stalled = wait_for(lambda: (s := session.snapshot())["status"] == "stalled" and s)
            assert "No space left" in stalled["error"] and "tries again" in stalled["error"]
            time.sleep(2.5)  # at least one retry, still failing
            later = session.snapshot()
            assert later["status"] == "stalled" and later["steps"] == stalled["steps"]
            assert session._thread.is_alive()
            # the last state saved is whole, and no temporary file is left beside it
            torch.load(folder / "checkpoint.pt", weights_only=True)
            assert sorted(files_of(folder)) == ["checkpoint.pt", "session.json"]
        finally:
            disk.free()
        freed = time.monotonic()
        wait_for(lambda: session.snapshot()["steps"] > stalled["steps"] + 20, timeout=10)
        assert time.monotonic() - freed < 10
        state = session.snapshot()
        assert state["status"] == "running" and state["error"] is None
    finally:
        session.stop()
    # nothing lost: the saved state holds every step trained, and resumes from it
    resumed = LiveSession(str(folder), ScriptedListener(), {}, options)
    assert resumed.resumed and resumed.counters.steps >= stalled["steps"] + 20
