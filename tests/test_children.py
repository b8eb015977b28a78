"""``voicereward experiment`` killed with ``kill -9`` leaves no process behind: its pool
workers, manager and resource tracker end with it (voicereward.experiments.children)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")


def _stat(pid: int) -> tuple[str, int] | None:
    """(state, parent pid) of a process, None when it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return None
    fields = text[text.rindex(")") + 2 :].split()  # the name in parentheses may hold spaces
    return fields[0], int(fields[1])


def _alive(pid: int) -> bool:
    stat = _stat(pid)
    return stat is not None and stat[0] not in ("Z", "X")  # a zombie has ended


def _children(pid: int) -> set[int]:
    found = set()
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit() and (stat := _stat(int(entry.name))) and stat[1] == pid:
            found.add(int(entry.name))
    return found


def _wait_until(predicate, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.1)
    return predicate()


def test_killing_the_experiment_command_ends_all_its_children(tmp_path):
    repo = Path(__file__).parents[1]
    command = [
        sys.executable,
        str(repo / "cli.py"),
        "experiment",
        "--runs",
        "2",
        "--episodes",
        "1000000",  # hours: the workers are busy training when the parent dies
        "--optimizers",
        "adam",
        "--feedback",
        "none",
        "--trainer",
        "oracle",
        "--workers",
        "2",
        "--batch-size",
        "1",
        "--out",
        str(tmp_path / "experiment"),
        "--json",
    ]
    env = os.environ | {"PYTHONPATH": str(repo)}
    parent = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    children: set[int] = set()
    try:
        # resource tracker, manager, two pool workers
        started = _wait_until(lambda: len(_children(parent.pid)) >= 4, timeout=120)
        children = _children(parent.pid)
        assert started, f"{len(children)} children; exit status {parent.poll()}"
        time.sleep(1.0)  # let the workers get past their initializer into training
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait(timeout=10)
        assert _wait_until(lambda: not any(_alive(pid) for pid in children), timeout=15), [
            pid for pid in children if _alive(pid)
        ]
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()
        for pid in children:  # what this test must not leave behind when it fails
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)
