"""Uploads are judged before they are buffered (issue 33): the waiting step, the caps, the
declared size and a free upload slot are checked on the headers, so a refused upload's body
is never read, and memory stays bounded however many clients upload at once.

The ASGI exchange is driven directly (as in test_live_limits.py) to count the body bytes the
app had asked for when it answered; the last test measures the RSS of a server process.
"""

from __future__ import annotations

import asyncio
import io
import json
import socket
import threading
import time

import numpy as np
import pytest
import soundfile as sf
from live_helpers import SMALL, ScriptedListener, wait_for, wav_bytes
from live_server_process import ServerProcess

from voicereward.live.server import create_app
from voicereward.live.session import LiveOptions, LiveSession

CHUNK = 65_536


def scope_of(step: int, size: int | None, content_type: bytes = b"audio/wav") -> dict:
    headers = [(b"host", b"127.0.0.1:8000"), (b"content-type", content_type)]
    if size is not None:
        headers.append((b"content-length", str(size).encode()))
    return {
        "type": "http",
        "asgi": {"version": "3.0"},
        "http_version": "1.1",
        "method": "POST",
        "scheme": "http",
        "path": "/api/feedback",
        "raw_path": b"/api/feedback",
        "query_string": f"step={step}".encode(),
        "root_path": "",
        "headers": headers,
        "client": ("127.0.0.1", 50000),
        "server": ("127.0.0.1", 8000),
    }


class Upload:
    """One upload's ASGI exchange; ``gate`` (an asyncio.Event) holds its body after the first
    chunk until set."""

    def __init__(self, body: bytes, gate: asyncio.Event | None = None) -> None:
        self.body, self.gate = body, gate
        self.sent, self.read_when_answered, self.status, self.answer = 0, None, None, b""

    async def receive(self):
        if self.status is not None or self.sent >= len(self.body):
            return {"type": "http.disconnect"}
        if self.sent > 0 and self.gate is not None:
            await self.gate.wait()
        chunk = self.body[self.sent : self.sent + CHUNK]
        self.sent += len(chunk)
        return {"type": "http.request", "body": chunk, "more_body": self.sent < len(self.body)}

    async def send(self, message):
        if message["type"] == "http.response.start":
            self.status, self.read_when_answered = message["status"], self.sent
        elif message["type"] == "http.response.body":
            self.answer += message.get("body", b"")

    def error(self) -> str:
        return json.loads(self.answer)["error"]


@pytest.fixture
def waiting_session(tmp_path):
    session = LiveSession(str(tmp_path), ScriptedListener(), SMALL, LiveOptions(wait_seconds=0))
    session.start()
    wait_for(lambda: session.snapshot()["waiting"])
    yield session
    session.stop()


def test_an_upload_for_a_step_that_is_not_waiting_is_refused_unread(waiting_session):
    app = create_app(waiting_session)
    body = wav_bytes(2.0)
    for size in (len(body), None):  # declared, or chunked
        upload = Upload(body)
        asyncio.run(app(scope_of(99, size), upload.receive, upload.send))
        assert upload.status == 409 and "not waiting" in upload.error()
        assert upload.read_when_answered == 0
    assert not list((waiting_session.record.folder / "audio").iterdir())


def test_uploads_beyond_the_slots_are_refused_unread_with_429(waiting_session):
    app = create_app(waiting_session, max_uploads=2)
    step = waiting_session.snapshot()["waiting"]["step"]
    body = wav_bytes(5.0)  # three chunks: the held ones stop after the first

    async def scenario():
        gate = asyncio.Event()
        held = [Upload(body, gate) for _ in range(2)]  # read slowly: they hold both slots
        tasks = [
            asyncio.create_task(app(scope_of(step, len(body)), u.receive, u.send)) for u in held
        ]
        while not all(u.sent for u in held):
            await asyncio.sleep(0.01)
        refused = [Upload(body) for _ in range(20)]
        for upload in refused:
            await app(scope_of(step, len(body)), upload.receive, upload.send)
        gate.set()
        await asyncio.gather(*tasks)
        return held, refused

    held, refused = asyncio.run(scenario())
    for upload in refused:
        assert upload.status == 429 and upload.read_when_answered == 0
        assert "send it again" in upload.error()
    statuses = sorted(u.status for u in held)
    assert statuses[0] == 200  # one is applied, the other finds the step resolved
    wait_for(lambda: waiting_session.snapshot()["feedback_applied"] == 1)


def test_a_content_length_that_is_no_number_is_refused_unread(waiting_session):
    app = create_app(waiting_session)
    upload = Upload(wav_bytes())
    scope = scope_of(0, None)
    scope["headers"].append((b"content-length", b"12; drop"))
    asyncio.run(app(scope, upload.receive, upload.send))
    assert upload.status == 413 and upload.read_when_answered == 0


def big_wav() -> bytes:
    """9.9 s of 48 kHz 32-bit stereo noise: 3.8 MB, under every cap, decoded in full."""
    rng = np.random.default_rng(0)
    samples = (rng.uniform(-0.3, 0.3, (475_200, 2)) * 2**31).astype(np.int32)
    buffer = io.BytesIO()
    sf.write(buffer, samples, 48_000, format="WAV", subtype="PCM_32")
    return buffer.getvalue()


def upload_over_socket(port: int, body: bytes, results: list, start: threading.Event) -> None:
    head = (
        f"POST /api/feedback?step=0 HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n"
        f"Content-Type: audio/wav\r\nContent-Length: {len(body)}\r\nConnection: close\r\n\r\n"
    ).encode()
    start.wait()
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=60) as conn:
            conn.sendall(head)
            try:
                conn.sendall(body)
            except OSError:
                pass  # answered (and closed) before the body was all sent
            data = b""
            while chunk := conn.recv(65536):
                data += chunk
        results.append(int(data.split(b" ", 2)[1]) if data else "closed")
    except OSError as exc:
        results.append(type(exc).__name__)


def test_concurrent_big_uploads_keep_the_server_memory_bounded(tmp_path):
    server = ServerProcess(tmp_path / "session", tmp_path / "server.log")
    try:
        server.wait_ready()
        time.sleep(1.0)  # let the session settle into its first wait
        idle = server.rss_kb()
        server.reset_peak_rss()
        body, results, start = big_wav(), [], threading.Event()
        clients = [
            threading.Thread(target=upload_over_socket, args=(server.port, body, results, start))
            for _ in range(80)
        ]
        for client in clients:
            client.start()
        start.set()
        for client in clients:
            client.join(120)
        peak = server.rss_kb("VmHWM")
        # the trainer counts the applied feedback once it has learnt from it
        state = wait_for(
            lambda: (s := json.loads(server.get("/api/state")[1]))["feedback_applied"] and s
        )
    finally:
        server.stop()
    assert state["feedback_applied"] == 1
    assert results.count(200) >= 1
    assert sum(r in (409, 429, 503) for r in results) >= 40, results
    # 80 x 3.8 MB read in full (and copied, and decoded) would be well over 300 MB; bounded,
    # the reads and the connections' buffers stay near 100 MB (70-105 MB measured)
    assert (peak - idle) / 1024 < 200, (idle, peak)
