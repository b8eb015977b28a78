"""The live page's server against issue 33's attacks at full size; prints the figures.

1. **Slowloris**: ``--connections`` (20,000) connections from 127.0.0.1, each sending part of
   a request head (``GET /api/state HTTP/1.1\\r\\nHost: x\\r\\nX-a: ``) and stopping, opened by
   ``--flooders`` processes, then held for ``--hold`` seconds. Meanwhile the token holder
   sends ``GET /api/state`` with the token every 0.2 s on a new connection: its latencies,
   the growth of the server's log, the server's open file descriptors and its connection
   guard's counters are reported. (Targets: answered in < 1 s, log < 1 MB.)
2. **Uploads**: ``--uploads`` (300) concurrent 3.8 MB WAV uploads (9.9 s of 48 kHz 32-bit
   stereo) for the waiting step; the server's idle RSS and its peak (VmHWM, reset first)
   are reported, with the answers' statuses. (Target: peak < idle + 300 MB.)

The server is tests/live_server_process.py (a small session, a scripted listener) in its own
process, with the default limits of :class:`voicereward.live.connections.ConnectionLimits`.
``--plain`` serves it with a plain uvicorn configuration instead (the page as it was served
before the guard) for a before/after comparison of part 1.

    .venv/bin/python eval/live_flood_bench.py [--connections 20000] [--uploads 300]
"""

from __future__ import annotations

import argparse
import asyncio
import io
import json
import multiprocessing
import os
import resource
import socket
import statistics
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from live_server_process import ServerProcess  # noqa: E402

TOKEN = "bench-token"
HALF_HEAD = b"GET /api/state HTTP/1.1\r\nHost: x\r\nX-a: "


def _raise_fd_limit() -> int:
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    resource.setrlimit(resource.RLIMIT_NOFILE, (hard, hard))
    return hard


def _flooder(port: int, count: int, hold: float, source: str, opened, ready) -> None:
    """One process opening ``count`` half-open connections and holding them."""
    _raise_fd_limit()

    async def run() -> int:
        loop = asyncio.get_running_loop()
        sockets, gate = [], asyncio.Semaphore(500)

        async def one() -> None:
            async with gate:
                conn = socket.socket()
                conn.setblocking(False)
                try:
                    conn.bind((source, 0))
                    await loop.sock_connect(conn, ("127.0.0.1", port))
                    await loop.sock_sendall(conn, HALF_HEAD)
                except OSError:
                    conn.close()
                    return
                sockets.append(conn)

        await asyncio.gather(*(one() for _ in range(count)))
        return len(sockets), sockets

    made, sockets = asyncio.run(run())
    with opened.get_lock():
        opened.value += made
    ready.release()
    time.sleep(hold)
    for conn in sockets:
        conn.close()


def slowloris(args, folder: Path) -> dict:
    extra = ["--plain"] if args.plain else []
    server = ServerProcess(folder / "session", folder / "server.log", "--token", TOKEN, *extra)
    try:
        server.wait_ready(TOKEN)
        log_before = server.log.stat().st_size
        fds_before = server.open_fds()
        latencies: list[tuple[float, float]] = []  # (when, seconds)
        failures: list[tuple[float, str]] = []
        peak_fds = [fds_before]
        stop = threading.Event()

        def probe() -> None:
            while not stop.is_set():
                start = time.monotonic()
                try:
                    status, _ = server.get("/api/state", TOKEN, timeout=10)
                    if status == 200:
                        latencies.append((start, time.monotonic() - start))
                    else:
                        failures.append((start, str(status)))
                except OSError as exc:
                    failures.append((start, type(exc).__name__))
                try:
                    peak_fds[0] = max(peak_fds[0], server.open_fds())
                except OSError:
                    pass
                stop.wait(0.2)

        opened = multiprocessing.Value("i", 0)
        ready = multiprocessing.Semaphore(0)
        share = args.connections // args.flooders
        flooders = [
            multiprocessing.Process(
                target=_flooder,
                args=(server.port, share, args.hold, args.flood_from, opened, ready),
            )
            for _ in range(args.flooders)
        ]
        started = time.monotonic()
        prober = threading.Thread(target=probe)
        prober.start()
        for flooder in flooders:
            flooder.start()
        for _ in flooders:
            ready.acquire()
        opened_at = time.monotonic()
        opened_in = opened_at - started
        for flooder in flooders:
            flooder.join()
        stop.set()
        prober.join()
        stats = {} if args.plain else server.stats(TOKEN)
        log_growth = server.log.stat().st_size - log_before
    finally:
        server.stop()

    def phase(holding: bool) -> dict:
        times = [s for when, s in latencies if (when >= opened_at) == holding]
        failed = [f for when, f in failures if (when >= opened_at) == holding]
        return {
            "requests": len(times) + len(failed),
            "failures": Counter(failed),
            "latency_median_s": round(statistics.median(times), 4) if times else None,
            "latency_max_s": round(max(times), 4) if times else None,
        }

    return {
        "mode": "plain uvicorn" if args.plain else "guarded",
        "flood_from": args.flood_from,
        "connections_opened": opened.value,
        "seconds_to_open": round(opened_in, 1),
        "held_seconds": args.hold,
        "token_holder_while_opening": phase(False),
        "token_holder_while_held": phase(True),
        "server_log_growth_bytes": log_growth,
        "server_fds_idle": fds_before,
        "server_fds_peak": peak_fds[0],
        "guard": {k: stats.get(k) for k in ("accepted", "evicted", "refused", "timed_out")},
    }


def big_wav() -> bytes:
    import numpy as np
    import soundfile as sf

    rng = np.random.default_rng(0)
    samples = (rng.uniform(-0.3, 0.3, (475_200, 2)) * 2**31).astype(np.int32)
    buffer = io.BytesIO()
    sf.write(buffer, samples, 48_000, format="WAV", subtype="PCM_32")
    return buffer.getvalue()


async def _uploads(port: int, body: bytes, count: int) -> list:
    head = (
        f"POST /api/feedback?step=0 HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n"
        f"Content-Type: audio/wav\r\nContent-Length: {len(body)}\r\n\r\n"
    ).encode()

    async def one():
        try:
            reader, writer = await asyncio.open_connection("127.0.0.1", port)
        except OSError as exc:
            return type(exc).__name__
        try:
            writer.write(head + body)
            drain = asyncio.ensure_future(writer.drain())
            line = await asyncio.wait_for(reader.readline(), 120)
            drain.cancel()
            return int(line.split(b" ", 2)[1]) if line else "closed"
        except (TimeoutError, OSError) as exc:
            return type(exc).__name__
        finally:
            writer.close()

    return await asyncio.gather(*(one() for _ in range(count)))


def uploads(args, folder: Path) -> dict:
    server = ServerProcess(folder / "session-uploads", folder / "server-uploads.log")
    try:
        server.wait_ready()
        time.sleep(1.0)
        idle = server.rss_kb()
        reset = server.reset_peak_rss()
        body = big_wav()
        started = time.monotonic()
        results = asyncio.run(_uploads(server.port, body, args.uploads))
        seconds = time.monotonic() - started
        peak = server.rss_kb("VmHWM") if reset else None
        time.sleep(1.0)  # the trainer counts an applied feedback once it has learnt from it
        state = json.loads(server.get("/api/state")[1])
    finally:
        server.stop()
    return {
        "uploads": args.uploads,
        "upload_bytes": len(body),
        "seconds": round(seconds, 1),
        "answers": Counter(map(str, results)),
        "feedback_applied": state["feedback_applied"],
        "server_rss_idle_mb": round(idle / 1024, 1),
        "server_rss_peak_mb": None if peak is None else round(peak / 1024, 1),
        "peak_growth_mb": None if peak is None else round((peak - idle) / 1024, 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--connections", type=int, default=20_000)
    parser.add_argument("--flooders", type=int, default=2)
    parser.add_argument("--hold", type=float, default=10.0)
    parser.add_argument(
        "--flood-from", default="127.0.0.1", help="the flood's source address (127.0.0.x)"
    )
    parser.add_argument("--uploads", type=int, default=300)
    parser.add_argument("--plain", action="store_true", help="part 1 against plain uvicorn")
    parser.add_argument("--skip", choices=("slowloris", "uploads"), action="append", default=[])
    args = parser.parse_args()
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    print(f"file descriptor limit (hard): {_raise_fd_limit()}", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        if "slowloris" not in args.skip:
            print(json.dumps({"slowloris": slowloris(args, folder)}, indent=2), flush=True)
        if "uploads" not in args.skip:
            print(json.dumps({"uploads": uploads(args, folder)}, indent=2), flush=True)


if __name__ == "__main__":
    main()
