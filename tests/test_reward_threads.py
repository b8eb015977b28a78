"""The speech pipeline leaves the caller's torch thread count alone, and gives the same
reward whichever thread calls it first (each case in a fresh interpreter: what a first call
changes is per process)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

CALLER_THREADS = 3  # not a machine's default, so a change shows

PROBE = f"""
import json, sys, threading
import torch
torch.set_num_threads({CALLER_THREADS})
from voicereward.reward.pipeline import VoiceFeedback
from voicereward.speech.tts import synthesize
from voicereward.speech.vad import speech_probabilities

clip = synthesize("Well done, that was good")
feedback = VoiceFeedback("pocketsphinx")
seen = {{}}
def worker():
    torch.set_num_threads(2)
    feedback(clip, 16000)
    seen["worker"] = torch.get_num_threads()
if sys.argv[1] == "worker-first":
    thread = threading.Thread(target=worker)
    thread.start()
    thread.join()
result = feedback(clip, 16000)
speech_probabilities(clip)
print(json.dumps({{"score": result.score, "main": torch.get_num_threads(), **seen}}))
"""


def _start_probe(order: str) -> subprocess.Popen:
    repo = Path(__file__).parents[1]
    return subprocess.Popen(
        [sys.executable, "-c", PROBE, order],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(repo)},
    )


@pytest.fixture(scope="module")
def probes() -> dict[str, dict]:
    # both interpreters at once: each spends most of its time loading the models
    started = {order: _start_probe(order) for order in ("worker-first", "main-first")}
    results = {}
    for order, process in started.items():
        out, err = process.communicate(timeout=300)
        assert process.returncode == 0, err[-2000:]
        results[order] = json.loads(out.strip().splitlines()[-1])
    return results


def test_the_pipeline_does_not_change_the_callers_torch_threads(probes):
    assert probes["main-first"]["main"] == CALLER_THREADS
    assert probes["worker-first"]["main"] == CALLER_THREADS
    assert probes["worker-first"]["worker"] == 2


def test_the_reward_does_not_depend_on_which_thread_calls_first(probes):
    score = probes["main-first"]["score"]
    assert score is not None and score > 0
    assert probes["worker-first"]["score"] == score  # exactly: not within a tolerance
