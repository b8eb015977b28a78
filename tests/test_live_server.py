"""The live trainer's HTTP API and page, through Starlette's TestClient (scripted listener)."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
import soundfile as sf
from live_helpers import LOCAL_URL, SMALL, ScriptedListener, wait_for, wav_bytes
from PIL import Image
from starlette.testclient import TestClient

from voicereward.live.server import create_app
from voicereward.live.session import LiveOptions, LiveSession


@pytest.fixture
def served(tmp_path):
    """A running app over a fresh session; yields (client, session, listener)."""
    listener = ScriptedListener()
    options = LiveOptions(wait_seconds=0, max_utterance_seconds=2.0, eval_seconds=60)
    session = LiveSession(str(tmp_path), listener, SMALL, options)
    app = create_app(session, max_upload_bytes=200_000)
    with TestClient(app, base_url=LOCAL_URL) as client:
        yield client, session, listener


def waiting(client: TestClient) -> dict:
    return wait_for(lambda: client.get("/api/state").json()["waiting"])


def test_the_page_and_its_scripts_are_served_locally(served):
    client, _, _ = served
    page = client.get("/")
    assert page.status_code == 200 and "Hold to talk" in page.text
    assert "http" not in page.text.replace("http-equiv", "")  # nothing from elsewhere
    assert "/static/mic.js" in page.text and "/static/app.js" in page.text
    script = client.get("/static/app.js")
    assert script.status_code == 200 and "mic.capture(" in script.text
    shared = client.get("/static/mic.js")
    assert shared.status_code == 200 and "getUserMedia" in shared.text
    assert client.get("/static/style.css").status_code == 200
    worklet = client.get("/static/recorder-worklet.js")
    assert worklet.status_code == 200 and 'registerProcessor("recorder"' in worklet.text


def test_state_describes_the_waiting_step_and_its_images(served):
    client, _, _ = served
    step = waiting(client)
    state = client.get("/api/state").json()
    assert state["status"] == "waiting" and state["feedback_remaining"] == 12
    assert step["action_name"] in ("downdown", "down", "keep", "up", "upup")
    png = client.get(f"/api/image/{step['obs']}.png")
    assert png.headers["content-type"] == "image/png"
    assert Image.open(io.BytesIO(png.content)).size == (170, 128)
    assert client.get("/api/image/99999.png").status_code == 404


def test_uploaded_feedback_is_applied_to_the_waiting_step(served, tmp_path):
    client, session, listener = served
    step = waiting(client)["step"]
    listener.reward = 0.8
    answer = client.post(f"/api/feedback?step={step}", content=wav_bytes())
    assert answer.status_code == 200
    result = answer.json()
    assert result["applied"] and result["reward"] == 0.8 and result["transcript"] == "scripted"
    state = wait_for(lambda: (s := client.get("/api/state").json())["steps"] > step and s)
    assert state["feedback_remaining"] == 11
    assert state["feedback_sum"] == pytest.approx(0.8)
    event = json.loads((tmp_path / "events.jsonl").read_text().splitlines()[0])
    assert event["applied"] and event["step"] == step and event["audio"] == result["audio"]


def test_non_audio_and_oversized_uploads_are_refused_with_a_message(served):
    client, _, listener = served
    step = waiting(client)["step"]
    not_audio = client.post(f"/api/feedback?step={step}", content=b"%PDF-1.4 not a recording")
    assert not_audio.status_code == 400
    assert "the upload is not audio" in not_audio.json()["error"]
    too_long = client.post(f"/api/feedback?step={step}", content=wav_bytes(seconds=3.0))
    assert too_long.status_code == 400 and "limit is 2 s" in too_long.json()["error"]
    too_big = client.post(f"/api/feedback?step={step}", content=b"\0" * 300_000)
    assert too_big.status_code == 413
    no_step = client.post("/api/feedback", content=wav_bytes())
    assert no_step.status_code == 400 and "step" in no_step.json()["error"]
    assert listener.heard == 0
    assert client.get("/api/state").json()["waiting"]["step"] == step


def test_skip_pause_and_resume(served):
    client, _, _ = served
    step = waiting(client)["step"]
    assert client.post(f"/api/skip?step={step}").json() == {"skipped": step}
    assert client.post(f"/api/skip?step={step}").status_code == 409
    assert client.post("/api/pause").json() == {"paused": True}
    wait_for(lambda: client.get("/api/state").json()["status"] == "paused")
    client.post("/api/resume")
    wait_for(lambda: client.get("/api/state").json()["status"] != "paused")


def test_no_client_path_reaches_the_filesystem(served):
    client, _, _ = served
    for path in ("/static/../session.py", "/static/%2e%2e/session.py", "/static/../../errors.py"):
        answer = client.get(path)
        assert answer.status_code == 404, path
        assert "LiveSession" not in answer.text


def test_the_session_is_saved_when_the_server_stops(tmp_path):
    listener = ScriptedListener()
    session = LiveSession(str(tmp_path), listener, SMALL, LiveOptions(wait_seconds=0))
    with TestClient(create_app(session), base_url=LOCAL_URL) as client:
        step = waiting(client)["step"]
        client.post(f"/api/feedback?step={step}", content=wav_bytes())
        wait_for(lambda: client.get("/api/state").json()["feedback_applied"] == 1)
    resumed = LiveSession(str(tmp_path), listener, {}, LiveOptions(wait_seconds=0))
    assert resumed.resumed and resumed.counters.feedback_applied == 1


def test_uploads_for_other_steps_and_huge_decodes_are_refused_unstored(served, tmp_path):
    client, _, listener = served
    step = waiting(client)["step"]
    for other in (-1, 10**30, step + 99):
        answer = client.post(f"/api/feedback?step={other}", content=wav_bytes())
        assert answer.status_code == 409 and "not waiting" in answer.json()["error"], other
    # 1 s of 8-channel 384 kHz silence: 4 kB of FLAC, 3 M samples once decoded
    flac = io.BytesIO()
    sf.write(flac, np.zeros((384_000, 8), dtype=np.int16), 384_000, format="FLAC")
    answer = client.post(f"/api/feedback?step={step}", content=flac.getvalue())
    assert answer.status_code == 400 and "would decode to 3,072,000 samples" in answer.text
    assert listener.heard == 0
    assert not (tmp_path / "events.jsonl").exists() and not list((tmp_path / "audio").iterdir())
