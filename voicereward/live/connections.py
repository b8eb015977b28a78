"""Connection hygiene for the pages' HTTP server (uvicorn, h11): timeouts, connection caps and a
log that a flood cannot fill.

What uvicorn offers is used as it is: ``timeout_keep_alive`` (idle keep-alive connections are
closed), ``h11_max_incomplete_event_size`` (a request head is at most 16 KiB) and ``backlog``.
What it lacks is added by :class:`GuardedH11Protocol`, a subclass of uvicorn's own h11
protocol handed to uvicorn as its ``http`` class (uvicorn has no setting for any of these):

- **a deadline for each request head** (``header_seconds``), armed when a connection opens
  and whenever it waits for its next request, cancelled when the head is complete. uvicorn
  only times out a connection that sends *nothing* for ``timeout_keep_alive`` seconds (each
  byte restarts that clock), so a client sending a header line every few seconds (slowloris)
  held its connection, before any check (the token's included) could run, for ever;
- **a deadline for each request body** (``body_seconds``), from the head to the body's end:
  an upload dribbled byte by byte, or one the server refused without reading whose rest is
  never sent, is cut off;
- **caps on open connections**, in all (``max_connections``) and per client address
  (``max_per_client``). At a cap a new connection takes the place of the oldest one that has
  no request in progress (a half-sent head, an idle keep-alive, the unread rest of a refused
  body: nothing that was answered is lost), those that never completed a request first; only
  when every connection is busy with a request is the new one refused (a 503 and close).
  So a flood of half-open connections, even from the token holder's own address, can neither
  exhaust the file descriptors nor keep the token holder out. uvicorn's
  ``limit_concurrency`` is not used: it counts half-open connections too and then answers
  503 to every request, the token holder's included, logging a warning for each;
- **a log that stays small**: :class:`RepeatFilter` lets a repeated message (uvicorn's
  "Invalid HTTP request", asyncio's "socket.accept() out of system resource" with its
  traceback, the refusals here) through a few times a minute, without its traceback after
  the first, and says how many it dropped.

Memory: each connection buffers at most its head (16 KiB) and uvicorn's 64 KiB of body (plus
one 256 KiB read) until the application reads it, so (``max_connections`` + 256) x 0.35 MB
bounds the connections' buffers (180 MB at the default 256, counting a moment's overflow of
fresh connections); the uploads being decoded are bounded by the application
(:data:`voicereward.live.server.MAX_CONCURRENT_UPLOADS`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import resource
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any

import h11
from uvicorn.protocols.http.h11_impl import H11Protocol

log = logging.getLogger(__name__)

_REFUSAL_BODY = b'{"error": "too many connections to this server; try again shortly"}'
RETRY_REFUSAL = (
    b"HTTP/1.1 503 Service Unavailable\r\ncontent-type: application/json\r\n"
    + b"content-length: %d\r\nretry-after: 1\r\nconnection: close\r\n\r\n" % len(_REFUSAL_BODY)
    + _REFUSAL_BODY
)
"""The answer to a connection refused at a cap (written before its request is read)."""

FRESH = 1.0
"""Seconds a new connection that has sent nothing yet is safe from being closed to make room."""

OVERFLOW = 256
"""Fresh connections admitted beyond a cap while no older one can make room (one accept
burst); the caps are restored as the next connections arrive."""

FD_RESERVE = 64
"""File descriptors kept free for everything but the connections (session files, threads)."""


@dataclass(frozen=True)
class ConnectionLimits:
    """How long a request may take to arrive, and how many connections may be open.

    :param header_seconds: a request's head (request line and headers) must be complete this
        long after the connection opened or its previous answer was sent
    :param body_seconds: a request's body must be complete this long after its head
    :param keep_alive_seconds: an idle keep-alive connection is closed after this long
        (uvicorn's ``timeout_keep_alive``)
    :param max_connections: open connections in all
    :param max_per_client: open connections from one client address
    :param max_header_bytes: the largest request head (uvicorn's
        ``h11_max_incomplete_event_size``); a larger one is answered 400
    :param backlog: the listen queue (uvicorn's ``backlog``); also how many connections one
        accept burst may take, so it counts against the file descriptors. uvicorn's 2048
        was measured worse under a flood (bursts of unread connections beyond the caps are
        refused, the token holder's among them) than 256 (eval/live_flood_bench.py)
    """

    header_seconds: float = 5.0
    body_seconds: float = 30.0
    keep_alive_seconds: int = 5
    max_connections: int = 256
    max_per_client: int = 32
    max_header_bytes: int = 16 * 1024
    backlog: int = 256

    def __post_init__(self) -> None:
        for name in ("header_seconds", "body_seconds"):
            if not 0 < getattr(self, name) < 1e6:  # NaN fails too
                raise ValueError(f"{name} must be a positive number of seconds")
        for name in ("keep_alive_seconds", "max_connections", "max_per_client", "backlog"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be at least 1")
        if self.max_header_bytes < 1024:
            raise ValueError("max_header_bytes must be at least 1024")

    @property
    def overflow(self) -> int:
        """How far fresh connections (not read yet) may overrun a cap, for a moment."""
        return min(OVERFLOW, self.backlog)

    def fitted_to_descriptors(self) -> ConnectionLimits:
        """These limits with ``max_connections`` lowered (if need be) so that the connections,
        one accept burst and :data:`FD_RESERVE` fit the process's file descriptor limit; the
        soft limit is first raised to the hard one (at most 65,536)."""
        soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
        wanted = self.max_connections + self.overflow + self.backlog + FD_RESERVE
        if soft != resource.RLIM_INFINITY and soft < wanted:
            ceiling = 65_536 if hard == resource.RLIM_INFINITY else min(hard, 65_536)
            with contextlib.suppress(ValueError, OSError):
                resource.setrlimit(resource.RLIMIT_NOFILE, (max(soft, ceiling), hard))
            soft = resource.getrlimit(resource.RLIMIT_NOFILE)[0]
        if soft == resource.RLIM_INFINITY or soft >= wanted:
            return self
        backlog = max(16, min(self.backlog, soft // 4))
        room = max(8, soft - backlog - min(OVERFLOW, backlog) - FD_RESERVE)
        if room < self.max_connections:
            log.warning(
                "only %d file descriptors: serving at most %d connections (instead of %d)",
                soft,
                room,
                self.max_connections,
            )
        return dataclasses.replace(
            self,
            backlog=backlog,
            max_connections=min(self.max_connections, room),
            max_per_client=min(self.max_per_client, room),
        )


@dataclass
class ConnectionStats:
    """What the guard did, for tests and the benchmark."""

    accepted: int = 0
    evicted: int = 0
    refused: int = 0
    timed_out: int = 0
    open: int = 0
    peak_open: int = 0
    per_client_peak: dict[str, int] = field(default_factory=dict)


class ConnectionRegistry:
    """The open connections of one server, oldest first, in all and per client address."""

    def __init__(self, limits: ConnectionLimits) -> None:
        self.limits = limits
        self.stats = ConnectionStats()
        self._all: OrderedDict[GuardedH11Protocol, None] = OrderedDict()
        self._by_client: dict[str, OrderedDict[GuardedH11Protocol, None]] = {}

    def admit(self, conn: GuardedH11Protocol) -> bool:
        """Register a new connection, making room at a cap; False: refuse it.

        At a cap the oldest idle connections are closed to make room (:meth:`_make_room`).
        Connections too fresh to have been read yet are spared, and while only such ones
        are left, the caps may be overrun by at most :data:`OVERFLOW` (which the file
        descriptor budget of :meth:`ConnectionLimits.fitted_to_descriptors` includes); the
        next connections bring the count back down."""
        limits = self.limits
        mine = self._by_client.get(conn.client_key)
        if mine is not None and len(mine) >= limits.max_per_client:
            self._make_room(mine, limits.max_per_client)
            if len(mine) >= limits.max_per_client + limits.overflow:
                return False
        if len(self._all) >= limits.max_connections:
            self._make_room(self._all, limits.max_connections)
            if len(self._all) >= limits.max_connections + limits.overflow:
                return False
        self._all[conn] = None
        mine = self._by_client.setdefault(conn.client_key, OrderedDict())
        mine[conn] = None
        stats = self.stats
        stats.accepted += 1
        stats.open = len(self._all)
        stats.peak_open = max(stats.peak_open, stats.open)
        peak = stats.per_client_peak.get(conn.client_key, 0)
        stats.per_client_peak[conn.client_key] = max(peak, len(mine))
        return True

    def _make_room(self, connections: OrderedDict[GuardedH11Protocol, None], cap: int) -> None:
        """Close the oldest idle connections among ``connections`` until one more fits under
        ``cap``, those that never completed a request first. Spared: connections with a
        request in progress, and those too fresh to have been read yet (one accept burst
        takes many connections at once: the first of them, the token holder's perhaps, must
        not make room for the rest before its request could even be read)."""
        now = time.monotonic()
        eligible = [c for c in connections if c.idle and (c.heard or now - c.made_at >= FRESH)]
        eligible.sort(key=lambda c: c.served)  # stable: oldest first within each kind
        for victim in eligible[: len(connections) - cap + 1]:
            self.stats.evicted += 1
            victim.drop()

    def remove(self, conn: GuardedH11Protocol) -> None:
        if conn in self._all:
            del self._all[conn]
            mine = self._by_client.get(conn.client_key)
            if mine is not None:
                mine.pop(conn, None)
                if not mine:
                    del self._by_client[conn.client_key]
            self.stats.open = len(self._all)

    def count(self, client: str | None = None) -> int:
        """Open connections, in all or from ``client``."""
        if client is None:
            return len(self._all)
        return len(self._by_client.get(client, ()))


class _LingeringTransport:
    """The transport as uvicorn sees it, but for one thing: closing after an answer sent
    before the request's body was all received half-closes instead, and the rest of the body
    is read and dropped until the client closes or the body deadline (a *lingering close*, as
    Apache and nginx do). Closing with unread data makes the kernel reset the connection, and
    a client still sending its upload (one refused unread: 409, 413, 429) would lose the
    answer to the reset."""

    def __init__(self, transport: Any, protocol: GuardedH11Protocol) -> None:
        self._transport, self._protocol = transport, protocol

    def __getattr__(self, name: str) -> Any:
        return getattr(self._transport, name)

    def close(self) -> None:
        protocol, transport = self._protocol, self._transport
        if (
            not transport.is_closing()
            and not protocol.lingering
            and protocol.conn.their_state is h11.SEND_BODY
            and transport.can_write_eof()
        ):
            protocol.lingering = True
            transport.write_eof()  # after what is buffered: the answer
            transport.resume_reading()
            return
        transport.close()

    def is_closing(self) -> bool:
        return self._protocol.lingering or self._transport.is_closing()


class GuardedH11Protocol(H11Protocol):
    """uvicorn's h11 protocol with the deadlines and caps of :class:`ConnectionLimits`; made
    per server by :func:`guarded_protocol` (which sets :attr:`registry`)."""

    registry: ConnectionRegistry

    def connection_made(self, transport: Any) -> None:  # type: ignore[override]
        self.lingering = False
        self.heard = False  # anything received yet
        self.made_at = time.monotonic()
        super().connection_made(_LingeringTransport(transport, self))
        self._timer: Any = None
        self._phase: str | None = None
        self.served = False
        self.refused = False
        self.client_key = self.client[0] if self.client else "local"
        if not self.registry.admit(self):
            self.refused = True
            self.registry.stats.refused += 1
            self.connections.discard(self)
            log.warning("refused a connection from %s: every connection is busy", self.client_key)
            transport.write(RETRY_REFUSAL)
            transport.close()
            return
        self._track()

    @property
    def idle(self) -> bool:
        """No request in progress: a head not complete yet, a keep-alive wait, or the rest of
        a body after its answer was sent."""
        return self.cycle is None or self.cycle.response_complete

    def drop(self) -> None:
        """Close now (a cap needs the room): the registry forgets it at once."""
        self.registry.remove(self)
        self._cancel()
        self.transport._transport.abort()

    def data_received(self, data: bytes) -> None:
        if self.refused or self.lingering:  # the rest of an answered request: dropped
            return
        self.heard = True
        super().data_received(data)
        self._track()

    def eof_received(self) -> bool | None:
        return None  # the client is done sending: close (a lingering close ends here)

    def on_response_complete(self) -> None:
        self.served = True
        super().on_response_complete()
        self._track()

    def connection_lost(self, exc: Exception | None) -> None:
        if not self.refused:
            self._cancel()
            self.registry.remove(self)
        super().connection_lost(exc)

    # -- deadlines --------------------------------------------------------------------------

    def _track(self) -> None:
        """Arm the deadline of what the connection waits for: a head, or a body."""
        if self.lingering:
            return  # the body deadline, still armed, ends the lingering close
        if self.transport.is_closing():
            self._cancel()
            return
        state = self.conn.their_state
        phase = "head" if state is h11.IDLE else "body" if state is h11.SEND_BODY else None
        if phase == self._phase:
            return
        self._cancel()
        self._phase = phase
        if phase is not None:
            limits = self.registry.limits
            seconds = limits.header_seconds if phase == "head" else limits.body_seconds
            self._timer = self.loop.call_later(seconds, self._expire)

    def _cancel(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None
        self._phase = None

    def _expire(self) -> None:
        """The head or body did not arrive in time: close (the application, if it waits for
        the body, sees a disconnect)."""
        self._timer = None
        real = self.transport._transport
        if not real.is_closing():
            self.registry.stats.timed_out += 1
            real.close()


def guarded_protocol(limits: ConnectionLimits) -> type[GuardedH11Protocol]:
    """A :class:`GuardedH11Protocol` class with its own registry, for one server."""
    return type(
        "GuardedH11Protocol",
        (GuardedH11Protocol,),
        {"registry": ConnectionRegistry(limits)},
    )


class RepeatFilter(logging.Filter):
    """Let a message (by logger and format string) through at most ``burst`` times per
    ``window`` seconds; later ones are dropped, and the next one let through says how many.
    Only the first of a window keeps its traceback."""

    def __init__(self, burst: int = 5, window: float = 60.0) -> None:
        super().__init__()
        self.burst, self.window = burst, window
        self._seen: dict[tuple[str, str], list[float | int]] = {}

    def filter(self, record: logging.LogRecord) -> bool:
        key = (record.name, str(record.msg))
        now = time.monotonic()
        entry = self._seen.get(key)
        if entry is None or now - entry[0] >= self.window:
            dropped = int(entry[2]) if entry is not None else 0
            entry = self._seen[key] = [now, 0, 0]
            if len(self._seen) > 1000:  # messages with their values in the format string
                self._seen = {key: entry}
            if dropped:
                record.msg = f"{record.msg} ({dropped} more like it in the last minute)"
        entry[1] += 1
        if entry[1] > self.burst:
            entry[2] += 1
            return False
        if entry[1] > 1 and record.exc_info:
            record.exc_info, record.exc_text = None, None
        return True


QUIETED_LOGGERS = ("uvicorn.error", "asyncio", __name__)
_REPEATS: RepeatFilter | None = None


def quiet_repeats() -> RepeatFilter:
    """Install one :class:`RepeatFilter` on the loggers a flood writes to (once a process)."""
    global _REPEATS
    if _REPEATS is None:
        _REPEATS = RepeatFilter()
        for name in QUIETED_LOGGERS:
            logging.getLogger(name).addFilter(_REPEATS)
    return _REPEATS
