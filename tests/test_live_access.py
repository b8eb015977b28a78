"""Only the page itself may use the live API: Host (DNS rebinding), Origin / Sec-Fetch-Site
(cross-site requests), upload Content-Type, and the token of a server off loopback."""

from __future__ import annotations

import pytest
from live_helpers import LOCAL_URL, SMALL, ScriptedListener, wait_for, wav_bytes
from starlette.testclient import TestClient

from voicereward.live.access import TOKEN_COOKIE, AccessPolicy, is_loopback
from voicereward.live.server import create_app
from voicereward.live.session import LiveOptions, LiveSession

EVIL = "http://evil.example"


def _serve(folder, access=None, base_url=LOCAL_URL):
    listener = ScriptedListener()
    options = LiveOptions(wait_seconds=0, eval_seconds=60)
    session = LiveSession(str(folder), listener, SMALL, options)
    return TestClient(create_app(session, access=access), base_url=base_url), session, listener


@pytest.fixture
def served(tmp_path):
    client, session, listener = _serve(tmp_path)
    with client:
        yield client, session, listener


def _waiting_step(client: TestClient) -> int:
    return wait_for(lambda: client.get("/api/state").json()["waiting"])["step"]


def _nothing_stored(folder) -> bool:
    return not (folder / "events.jsonl").exists() and not list((folder / "audio").iterdir())


def test_cross_origin_posts_are_refused_and_change_nothing(served, tmp_path):
    client, session, listener = served
    step = _waiting_step(client)
    attack = {"Origin": EVIL, "Content-Type": "text/plain"}
    for path in (f"/api/feedback?step={step}", "/api/pause", f"/api/skip?step={step}"):
        answer = client.post(path, content=wav_bytes(), headers=attack)
        assert answer.status_code == 403, path
        assert "cross-origin request from 'http://evil.example'" in answer.json()["error"]
    # a browser that sends no Origin still says where the request comes from
    cross_site = client.post("/api/pause", headers={"Sec-Fetch-Site": "cross-site"})
    assert cross_site.status_code == 403 and "cross-site" in cross_site.json()["error"]
    state = client.get("/api/state").json()
    assert listener.heard == 0 and not state["paused"] and state["waiting"]["step"] == step
    assert _nothing_stored(tmp_path)


def test_the_page_own_requests_pass(served):
    client, _, listener = served
    step = _waiting_step(client)
    own = {"Origin": LOCAL_URL, "Sec-Fetch-Site": "same-origin", "Content-Type": "audio/wav"}
    answer = client.post(f"/api/feedback?step={step}", content=wav_bytes(), headers=own)
    assert answer.status_code == 200 and answer.json()["applied"]
    assert client.post("/api/pause", headers=own).json() == {"paused": True}
    assert listener.heard == 1


def test_dns_rebinding_requests_are_refused(served, tmp_path):
    client, _, listener = served
    step = _waiting_step(client)
    rebound = {"Host": "evil.example"}
    for path in ("/", "/api/state", "/static/app.js", "/api/image/0.png"):
        answer = client.get(path, headers=rebound)
        assert answer.status_code == 403, path
        assert "Host 'evil.example' is not this server's address" in answer.json()["error"]
    posted = client.post(f"/api/feedback?step={step}", content=wav_bytes(), headers=rebound)
    assert posted.status_code == 403
    assert listener.heard == 0 and _nothing_stored(tmp_path)
    for local in ("localhost:8000", "127.0.0.1", "[::1]:8000"):
        assert client.get("/api/state", headers={"Host": local}).status_code == 200, local


def test_an_upload_declared_as_something_else_than_audio_is_refused(served, tmp_path):
    client, _, listener = served
    step = _waiting_step(client)
    for declared in ("text/plain", "application/x-www-form-urlencoded", "multipart/form-data"):
        answer = client.post(
            f"/api/feedback?step={step}", content=wav_bytes(), headers={"Content-Type": declared}
        )
        assert answer.status_code == 415 and "is not audio" in answer.json()["error"], declared
    assert listener.heard == 0 and _nothing_stored(tmp_path)


def test_a_server_off_loopback_needs_its_token(tmp_path):
    access = AccessPolicy.for_host("0.0.0.0")
    assert access.token and len(access.token) >= 32
    assert AccessPolicy.for_host("0.0.0.0").token != access.token  # random per server
    url = access.url("0.0.0.0", 8000)
    assert url == f"http://0.0.0.0:8000/?token={access.token}"
    client, _, listener = _serve(tmp_path, access, base_url="http://192.168.1.20:8000")
    with client:
        for path in ("/", "/api/state", "/api/image/0.png"):
            answer = client.get(path)
            assert answer.status_code == 403 and "needs its token" in answer.json()["error"]
        assert client.post("/api/pause").status_code == 403
        assert client.get("/api/state", params={"token": "guess"}).status_code == 403
        # the printed URL: a cookie, and the token taken out of the address bar
        opened = client.get(f"/?token={access.token}", follow_redirects=False)
        assert opened.status_code == 303 and opened.headers["location"] == "/"
        assert opened.cookies[TOKEN_COOKIE] == access.token
        page = client.get("/")  # the client now sends the cookie, as a browser does
        assert page.status_code == 200 and "Hold to talk" in page.text
        client.cookies.clear()
        header = {"Authorization": f"token {access.token}"}
        step = wait_for(lambda: client.get("/api/state", headers=header).json()["waiting"])
        answer = client.post(f"/api/feedback?step={step['step']}", content=wav_bytes())
        assert answer.status_code == 403 and listener.heard == 0
        answer = client.post(
            f"/api/feedback?step={step['step']}", content=wav_bytes(), headers=header
        )
        assert answer.status_code == 200 and listener.heard == 1
        # the token does not open the door to another website's requests
        for attack in ({"Host": "evil.example"}, {"Origin": EVIL}):
            answer = client.post("/api/pause", headers=header | attack)
            assert answer.status_code == 403


def test_loopback_needs_no_token_and_other_addresses_do():
    for host in ("127.0.0.1", "localhost", "::1", "127.0.0.2"):
        assert is_loopback(host) and AccessPolicy.for_host(host).token is None, host
    for host in ("0.0.0.0", "::", "192.168.1.20", "robot.lab"):
        assert not is_loopback(host) and AccessPolicy.for_host(host).token, host
    named = AccessPolicy.for_host("robot.lab")
    assert named.allows_host("robot.lab:8000") and named.allows_host("localhost:8000")
    assert not named.allows_host("evil.example:8000") and not named.allows_host("10.0.0.9")
