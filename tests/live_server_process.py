"""A live page served by a process of its own, for the tests and the benchmark that attack it
over real sockets (tests/test_live_hygiene.py, eval/live_flood_bench.py).

Run as a script: it builds a small session (``live_helpers.SMALL``, a scripted listener, step
0 waiting until feedback), serves it on 127.0.0.1 with the given limits, prints the port on
its first line of stdout, and logs to stderr as ``voicereward live`` does. ``GET /_stats``
(behind the same access checks) answers the connection guard's counters. ``--plain`` serves
it with a plain ``uvicorn.Config`` instead, as the page was served before the guard (to show
what the guard changes).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import socket
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--folder", required=True)
    parser.add_argument("--token", default=None)
    parser.add_argument("--nofile", type=int, default=None, help="file descriptor limit")
    parser.add_argument("--max-connections", type=int, default=256)
    parser.add_argument("--max-per-client", type=int, default=32)
    parser.add_argument("--header-seconds", type=float, default=5.0)
    parser.add_argument("--body-seconds", type=float, default=30.0)
    parser.add_argument("--max-uploads", type=int, default=4)
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--plain", action="store_true")
    args = parser.parse_args()
    if args.nofile is not None:
        resource.setrlimit(resource.RLIMIT_NOFILE, (args.nofile, args.nofile))

    import uvicorn
    from live_helpers import SMALL, ScriptedListener
    from starlette.responses import JSONResponse
    from starlette.routing import Route

    from voicereward.live.access import AccessPolicy
    from voicereward.live.connections import ConnectionLimits
    from voicereward.live.server import create_app, server_config
    from voicereward.live.session import LiveOptions, LiveSession

    options = LiveOptions(wait_seconds=0, eval_seconds=3600)
    session = LiveSession(
        args.folder, ScriptedListener(), SMALL | {"episodes": args.episodes}, options
    )
    access = AccessPolicy("127.0.0.1", args.token)
    app = create_app(session, access=access, max_uploads=args.max_uploads)
    limits = ConnectionLimits(
        header_seconds=args.header_seconds,
        body_seconds=args.body_seconds,
        max_connections=args.max_connections,
        max_per_client=args.max_per_client,
    )
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind(("127.0.0.1", 0))
    if args.plain:  # as `live` served the page before voicereward.live.connections
        config = uvicorn.Config(app, log_level="warning")
        registry = None
    else:
        config = server_config(app, "127.0.0.1", 0, limits)
        registry = config.http.registry

    async def stats(request):
        data = {} if registry is None else dict(registry.stats.__dict__)
        data["fitted"] = None if registry is None else registry.limits.__dict__
        return JSONResponse(data)

    app.router.routes.insert(0, Route("/_stats", stats))
    print(sock.getsockname()[1], flush=True)
    uvicorn.Server(config).run(sockets=[sock])


class ServerProcess:
    """:func:`main` in a child process: ``port``, ``pid``, the ``log`` file (its stderr)."""

    def __init__(self, folder: Path, log: Path, *args: str) -> None:
        self.log = log
        env = dict(os.environ, HF_HUB_OFFLINE="1", PYTHONPATH=str(HERE))
        self._log_file = open(log, "wb")  # noqa: SIM115 - closed in stop()
        self.process = subprocess.Popen(
            [sys.executable, str(HERE / "live_server_process.py"), "--folder", str(folder), *args],
            stdout=subprocess.PIPE,
            stderr=self._log_file,
            env=env,
        )
        line = self.process.stdout.readline()
        if not line.strip().isdigit():
            self.stop()
            raise RuntimeError(f"the server did not start: {log.read_text()[-2000:]}")
        self.port = int(line)
        self.pid = self.process.pid

    def wait_ready(self, token: str | None = None, timeout: float = 60.0) -> None:
        """Until it answers /api/state (its session built and started)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                status, _ = self.get("/api/state", token, timeout=2.0)
                if status == 200:
                    return
            except OSError:
                pass
            time.sleep(0.1)
        raise RuntimeError("the server did not answer")

    def get(self, path: str, token: str | None = None, timeout: float = 5.0) -> tuple[int, bytes]:
        """One GET on a new connection: (status, body)."""
        headers = f"Host: 127.0.0.1:{self.port}\r\nConnection: close\r\n"
        if token:
            headers += f"Authorization: token {token}\r\n"
        with socket.create_connection(("127.0.0.1", self.port), timeout=timeout) as conn:
            conn.sendall(f"GET {path} HTTP/1.1\r\n{headers}\r\n".encode())
            data = b""
            while chunk := conn.recv(65536):
                data += chunk
        head, _, body = data.partition(b"\r\n\r\n")
        return int(head.split(b" ", 2)[1]), body

    def stats(self, token: str | None = None) -> dict:
        return json.loads(self.get("/_stats", token)[1])

    def open_fds(self) -> int:
        return len(os.listdir(f"/proc/{self.pid}/fd"))

    def rss_kb(self, field: str = "VmRSS") -> int:
        for line in Path(f"/proc/{self.pid}/status").read_text().splitlines():
            if line.startswith(field + ":"):
                return int(line.split()[1])
        raise KeyError(field)

    def reset_peak_rss(self) -> bool:
        """Reset VmHWM (the peak RSS) to the current RSS; False where the kernel cannot."""
        try:
            Path(f"/proc/{self.pid}/clear_refs").write_text("5")
        except OSError:
            return False
        return True

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(20)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self.process.stdout.close()
        self._log_file.close()


if __name__ == "__main__":
    main()
