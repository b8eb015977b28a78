"""The live page's server under a hostile network (issue 33), over real loopback sockets:
slowloris, dribbled heads and bodies, connection caps per address and in all, a log that a
flood cannot fill, WebSocket scopes refused.

The server runs in a process of its own (tests/live_server_process.py) with a small file
descriptor limit, so that a few hundred half-open connections are enough to show what 20,000
did to a server allowed 20,000 (eval/live_flood_bench.py runs the full-size attack).
"""

from __future__ import annotations

import asyncio
import logging
import socket
import time

import pytest
from live_server_process import ServerProcess

from voicereward.live.access import AccessMiddleware, AccessPolicy
from voicereward.live.connections import OVERFLOW, ConnectionLimits, RepeatFilter

TOKEN = "hygiene-token"
HALF_HEAD = b"GET /api/state HTTP/1.1\r\nHost: x\r\nX-a: "
PER_CLIENT = 20
HEADER_SECONDS = 2.0
BODY_SECONDS = 2.0


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    folder = tmp_path_factory.mktemp("hygiene")
    process = ServerProcess(
        folder / "session",
        folder / "server.log",
        "--token",
        TOKEN,
        "--nofile",
        "256",
        "--max-per-client",
        str(PER_CLIENT),
        "--header-seconds",
        str(HEADER_SECONDS),
        "--body-seconds",
        str(BODY_SECONDS),
    )
    try:
        process.wait_ready(TOKEN)
        yield process
    finally:
        process.stop()


def half_open(port: int, count: int) -> list[socket.socket]:
    """``count`` connections that each send part of a request head, and stop."""
    sockets = []
    for _ in range(count):
        conn = socket.socket()
        conn.settimeout(5)
        try:
            conn.connect(("127.0.0.1", port))
            conn.sendall(HALF_HEAD)
        except OSError:  # refused or reset at once: the server made room by closing it
            pass
        sockets.append(conn)
    return sockets


def closed_by_server(conn: socket.socket, timeout: float) -> bool:
    """Whether the server closes ``conn`` within ``timeout`` seconds."""
    conn.settimeout(timeout)
    try:
        while True:
            data = conn.recv(4096)
            if not data:
                return True
    except (ConnectionResetError, BrokenPipeError, OSError) as exc:
        return not isinstance(exc, TimeoutError)


def timed_get(server: ServerProcess, path: str = "/api/state") -> tuple[float, int]:
    start = time.monotonic()
    status, _ = server.get(path, TOKEN, timeout=10)
    return time.monotonic() - start, status


def test_a_slowloris_flood_neither_starves_the_token_holder_nor_fills_the_log(server):
    log_before = server.log.stat().st_size
    fds_before = server.open_fds()
    flood = half_open(server.port, 300)  # more than the server's 256 file descriptors
    try:
        time.sleep(0.3)
        answers = [timed_get(server) for _ in range(3)]
        assert all(status == 200 for _, status in answers), answers
        assert max(seconds for seconds, _ in answers) < 1.0, answers
        # at most the per-address cap of them is open on the server's side (or one accept
        # burst more, for a moment)
        assert server.open_fds() <= fds_before + PER_CLIENT + 2
        stats = server.stats(TOKEN)
        assert stats["per_client_peak"]["127.0.0.1"] <= PER_CLIENT + OVERFLOW
        assert stats["evicted"] + stats["refused"] >= 300 - PER_CLIENT
        # and those are closed once their head is late
        assert all(closed_by_server(conn, HEADER_SECONDS + 3) for conn in flood[-PER_CLIENT:])
    finally:
        for conn in flood:
            conn.close()
    assert server.log.stat().st_size - log_before < 20_000


def test_a_head_sent_a_byte_at_a_time_is_cut_off_at_its_deadline(server):
    conn = socket.create_connection(("127.0.0.1", server.port))
    start = time.monotonic()
    closed_at = None
    try:
        for byte in HALF_HEAD + b"a" * 100:  # one byte every 0.25 s, never the end of the head
            try:
                conn.sendall(bytes([byte]))
            except OSError:
                closed_at = time.monotonic() - start
                break
            conn.settimeout(0.25)
            try:
                if conn.recv(4096) == b"":
                    closed_at = time.monotonic() - start
                    break
            except TimeoutError:
                pass
            except OSError:
                closed_at = time.monotonic() - start
                break
    finally:
        conn.close()
    # uvicorn alone restarts its keep-alive clock on every byte: the head could take for ever
    assert closed_at is not None and closed_at < HEADER_SECONDS + 1.5


def test_a_body_that_stops_coming_is_cut_off_at_its_deadline(server):
    conn = socket.create_connection(("127.0.0.1", server.port))
    try:
        conn.sendall(
            f"POST /api/feedback?step=0 HTTP/1.1\r\nHost: 127.0.0.1:{server.port}\r\n"
            f"Authorization: token {TOKEN}\r\nContent-Type: audio/wav\r\n"
            "Content-Length: 100000\r\n\r\nRIFF".encode()
        )
        start = time.monotonic()
        assert closed_by_server(conn, BODY_SECONDS + 3)
        assert time.monotonic() - start < BODY_SECONDS + 2
    finally:
        conn.close()
    status, _ = server.get("/api/state", TOKEN)
    assert status == 200


def test_an_idle_keep_alive_connection_is_closed(server):
    conn = socket.create_connection(("127.0.0.1", server.port))
    try:
        conn.sendall(
            f"GET /api/state HTTP/1.1\r\nHost: 127.0.0.1:{server.port}\r\n"
            f"Authorization: token {TOKEN}\r\n\r\n".encode()
        )
        conn.settimeout(5)
        assert conn.recv(65536).startswith(b"HTTP/1.1 200")
        start = time.monotonic()
        assert closed_by_server(conn, 10)
        assert time.monotonic() - start < HEADER_SECONDS + 1.5
    finally:
        conn.close()


def test_a_flood_of_bad_requests_writes_a_few_log_lines(server):
    before = server.log.read_bytes()
    for _ in range(200):
        with socket.create_connection(("127.0.0.1", server.port), timeout=5) as conn:
            conn.sendall(b"NOT HTTP AT ALL\r\n\r\n")
            try:
                while conn.recv(4096):
                    pass
            except OSError:
                pass
    time.sleep(0.2)
    added = server.log.read_bytes()[len(before) :]
    # uvicorn writes "Invalid HTTP request received." once per request: 200 lines
    assert added.count(b"Invalid HTTP request received.") <= 6
    assert len(added) < 5_000
    assert timed_get(server)[1] == 200


def test_the_caps_fit_the_file_descriptor_limit(server):
    fitted = server.stats(TOKEN)["fitted"]
    # 256 descriptors: the connections, their overflow, one accept burst and a reserve
    backlog = fitted["backlog"]
    assert fitted["max_connections"] + min(OVERFLOW, backlog) + backlog + 64 <= 256
    assert fitted["max_per_client"] == PER_CLIENT


def test_repeated_log_lines_are_dropped_and_counted():
    records = []
    logger = logging.getLogger("test.repeats")
    logger.propagate = False
    handler = logging.Handler()
    handler.emit = records.append
    logger.addHandler(handler)
    repeat = RepeatFilter(burst=3, window=0.5)
    logger.addFilter(repeat)
    try:
        for _ in range(1000):
            try:
                raise OSError(24, "Too many open files")
            except OSError:
                logger.exception("socket.accept() out of system resource")
        assert len(records) == 3
        assert records[0].exc_info and not records[1].exc_info  # one traceback only
        time.sleep(0.6)
        logger.warning("socket.accept() out of system resource")
        assert "997 more like it" in records[-1].getMessage()
    finally:
        logger.removeFilter(repeat)
        logger.removeHandler(handler)


def test_absurd_limits_are_refused():
    for bad in ({"header_seconds": float("nan")}, {"max_per_client": 0}, {"backlog": -1}):
        with pytest.raises(ValueError):
            ConnectionLimits(**bad)


def test_websocket_scopes_are_refused_and_lifespan_passes():
    reached = []

    async def app(scope, receive, send):
        reached.append(scope["type"])

    middleware = AccessMiddleware(app, AccessPolicy("127.0.0.1", "secret"))
    sent = []

    async def receive():
        return {"type": "websocket.connect"}

    async def send(message):
        sent.append(message)

    scope = {
        "type": "websocket",
        "path": "/ws",
        "query_string": b"",
        "headers": [(b"host", b"evil.example")],
    }
    asyncio.run(middleware(scope, receive, send))
    assert reached == [] and sent and sent[0]["type"] == "websocket.close"
    asyncio.run(middleware({"type": "lifespan"}, receive, send))
    assert reached == ["lifespan"]
