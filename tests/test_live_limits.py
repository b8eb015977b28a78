"""The live server's upload cap at its default value, seen from the raw ASGI exchange.

The app is called directly (no test client) so that the test sees exactly how many body bytes
the server asked for before it answered.
"""

from __future__ import annotations

import asyncio

import pytest
from live_helpers import SMALL, ScriptedListener

from voicereward.live.server import create_app
from voicereward.live.session import LiveOptions, LiveSession

DEFAULT_CAP = 4_000_000  # the documented default: 4 MB (10 s of 48 kHz stereo is 1.9 MB)
CHUNK = 65_536


def post_feedback(app, size: int, declare_length: bool = True) -> dict:
    """POST ``size`` bytes to ``/api/feedback?step=0``, the body offered in chunks.

    :return: the status, the JSON error, and how many body bytes the app had read when it
        started its answer
    """
    headers = [(b"host", b"127.0.0.1:8000"), (b"content-type", b"audio/wav")]
    if declare_length:
        headers.append((b"content-length", str(size).encode()))
    scope = {
        "type": "http",
        "asgi": {"version": "3.0"},
        "http_version": "1.1",
        "method": "POST",
        "scheme": "http",
        "path": "/api/feedback",
        "raw_path": b"/api/feedback",
        "query_string": b"step=0",
        "root_path": "",
        "headers": headers,
        "client": ("127.0.0.1", 50000),
        "server": ("127.0.0.1", 8000),
    }
    exchange = {"sent": 0, "read_when_answered": None, "status": None, "body": b""}

    async def receive():
        if exchange["status"] is not None or exchange["sent"] >= size:
            return {"type": "http.disconnect"}
        chunk = min(CHUNK, size - exchange["sent"])
        exchange["sent"] += chunk
        more = exchange["sent"] < size
        return {"type": "http.request", "body": b"\0" * chunk, "more_body": more}

    async def send(message):
        if message["type"] == "http.response.start":
            exchange["status"] = message["status"]
            exchange["read_when_answered"] = exchange["sent"]
        elif message["type"] == "http.response.body":
            exchange["body"] += message.get("body", b"")

    asyncio.run(app(scope, receive, send))
    return exchange


@pytest.fixture(scope="module")
def default_app(tmp_path_factory):
    """The app with its default cap, over a session that is never started (not needed to
    refuse or to decode an upload)."""
    folder = tmp_path_factory.mktemp("limits")
    session = LiveSession(str(folder), ScriptedListener(), SMALL, LiveOptions(wait_seconds=0))
    session.admit_upload = lambda step: None  # as if a step waited: the size checks are tested
    return create_app(session)


def test_an_over_cap_upload_with_a_content_length_is_refused_before_its_body_is_read(
    default_app,
):
    answer = post_feedback(default_app, DEFAULT_CAP + 1)
    assert answer["status"] == 413
    assert b"4,000,001 bytes; the limit is 4,000,000" in answer["body"]
    assert answer["read_when_answered"] == 0


def test_an_over_cap_upload_without_a_content_length_is_cut_off_at_the_cap(default_app):
    answer = post_feedback(default_app, 3 * DEFAULT_CAP, declare_length=False)
    assert answer["status"] == 413
    # read up to the first chunk past the cap, not the whole 12 MB
    assert DEFAULT_CAP < answer["read_when_answered"] <= DEFAULT_CAP + CHUNK


def test_an_upload_at_the_default_cap_passes_the_size_check(default_app):
    answer = post_feedback(default_app, DEFAULT_CAP)
    # read in full and handed to the session, which refuses it (nothing waits: the session is
    # not started) rather than the size check
    assert answer["read_when_answered"] == DEFAULT_CAP
    assert answer["status"] == 409 and b"not waiting" in answer["body"]
