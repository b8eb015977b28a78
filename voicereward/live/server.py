"""The live trainer's web server: one page and a small JSON API over a :class:`LiveSession`.

Routes (all local; the page fetches nothing from elsewhere):

- ``GET /``: the page (``static/index.html``, plain JS, no build step); ``GET /static/...``
- ``GET /api/state``: :meth:`LiveSession.snapshot` as JSON (the page polls it)
- ``GET /api/image/<index>.png``: a training image, by its index in the image bank
- ``POST /api/feedback?step=N``: the body is one utterance (WAV or any file libsndfile
  reads); the answer is the transcript and the feedback value, and whether it was applied.
  Optional ``recorded_ms_ago`` and ``shown_ms_ago`` say how long before sending the page
  began to record and showed the step: the start of speech the feedback is credited by
  (:mod:`voicereward.live.teacher`)
- ``POST /api/hold?step=N``: push-to-talk was pressed: the wait's clock stops for a while
- ``POST /api/skip?step=N``, ``POST /api/pause``, ``POST /api/resume``

Safety: binds 127.0.0.1 unless told otherwise; only the page itself may use the API (the
``Host``, ``Origin`` and, off loopback, token checks of :mod:`voicereward.live.access`);
uploads must not declare a non-audio ``Content-Type``, are capped in bytes before they are
read in full, and in duration and decoded size before they are decoded; anything that is not
audio is refused with a message the page shows; nothing the client sends names a file (audio
file names are chosen by :class:`voicereward.live.record.SessionRecord`, images are looked up
by integer index).

Judged before buffered: an upload's type, step, declared size and the session's caps are
checked on its headers, and at most :data:`MAX_CONCURRENT_UPLOADS` uploads are read and
decoded at a time (the others are refused at once with 429), so the uploads in memory are
bounded by about ``MAX_CONCURRENT_UPLOADS x 12 MB`` (a 4 MB body, its copy and its decoded
samples) whatever the number of clients. Connections (timeouts, caps per address and in all,
a log a flood cannot fill) are guarded by :mod:`voicereward.live.connections`. A write that
fails (a full disk) is answered with a JSON error, 507 for no space left, 500 otherwise.
"""

from __future__ import annotations

import errno
import io
import logging
import time
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from functools import lru_cache

from PIL import Image
from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.middleware import Middleware
from starlette.requests import ClientDisconnect, Request
from starlette.responses import FileResponse, JSONResponse, Response
from starlette.routing import Mount, Route
from starlette.staticfiles import StaticFiles

from voicereward import resources
from voicereward.errors import UserError
from voicereward.live.access import AccessMiddleware, AccessPolicy
from voicereward.live.connections import ConnectionLimits, guarded_protocol, quiet_repeats
from voicereward.live.session import LiveSession, NotAccepted
from voicereward.live.teacher import UploadTiming

log = logging.getLogger(__name__)

STATIC_DIR = resources.STATIC_DIR

MAX_UPLOAD_BYTES = 4_000_000
"""Uploads larger than this are refused unread (10 s of 48 kHz 16-bit stereo is 1.9 MB)."""

UPLOAD_TYPES = ("audio/", "application/octet-stream")
"""``Content-Type`` prefixes an upload may declare (none declared is accepted too): a
cross-site form or ``text/plain`` POST, sent without a CORS preflight, is refused."""


MAX_CONCURRENT_UPLOADS = 4
"""Uploads read and decoded at the same time; more are refused at once (429)."""


class UploadTooLarge(UserError):
    """The request body is over the upload limit."""


class UploadsBusy(UserError):
    """Every upload slot is taken (answer 429)."""


class UploadSlots:
    """At most ``size`` uploads read and decoded at once, the others refused rather than
    queued (a queue would hold their connections and, once read, their bodies). Used on the
    event loop only, so a counter is enough."""

    def __init__(self, size: int = MAX_CONCURRENT_UPLOADS) -> None:
        if size < 1:
            raise ValueError("at least one upload slot")
        self.size, self.taken = size, 0

    @asynccontextmanager
    async def slot(self) -> AsyncIterator[None]:
        """Hold a slot for the body's reading and decoding; :class:`UploadsBusy` if none."""
        if self.taken >= self.size:
            raise UploadsBusy(
                f"{self.taken} uploads are being read already, the most this server takes at "
                "once: send it again in a moment"
            )
        self.taken += 1
        try:
            yield
        finally:
            self.taken -= 1


def write_failure(exc: OSError) -> JSONResponse:
    """The answer to a write that failed: 507 for a full disk (or quota), 500 otherwise;
    nothing half-written is left (every file is written atomically)."""
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        message = "the server's disk is full: nothing was saved; free some space and try again"
        status = 507
    else:
        message = f"the server could not save it ({exc.strerror or exc}): nothing was saved"
        status = 500
    log.warning("a write failed: %s", exc)
    return JSONResponse({"error": message}, status_code=status)


def _busy(exc: UploadsBusy) -> JSONResponse:
    return JSONResponse({"error": str(exc)}, status_code=429, headers={"Retry-After": "1"})


def _error(message: str, status: int) -> JSONResponse:
    return JSONResponse({"error": message}, status_code=status)


def _step_of(request: Request) -> int:
    """The ``step`` query parameter as an int (:class:`UserError` if missing or not one)."""
    try:
        return int(request.query_params["step"])
    except (KeyError, ValueError) as exc:
        raise UserError("the request needs ?step=<the waiting step's number>") from exc


def _check_declared_size(request: Request, limit: int) -> None:
    """Refuse an upload whose ``Content-Length`` is over ``limit`` (or not a number)."""
    declared = request.headers.get("content-length")
    if declared is None:
        return  # chunked: cut off at the limit while it is read
    if not declared.strip().isdigit():
        raise UploadTooLarge(f"the upload declares a Content-Length of {declared!r}")
    if int(declared) > limit:
        raise UploadTooLarge(f"the upload is {int(declared):,} bytes; the limit is {limit:,}")


async def _read_capped(request: Request, limit: int) -> bytes:
    """The request body, refusing it unread when it declares more than ``limit`` bytes and as
    soon as it exceeds them; :class:`ClientDisconnect` when the client goes (or is cut off)."""
    _check_declared_size(request, limit)
    body = bytearray()
    async for chunk in request.stream():
        body += chunk
        if len(body) > limit:
            raise UploadTooLarge(f"the upload is over the limit of {limit:,} bytes")
    return bytes(body)


class UploadNotAudio(UserError):
    """The request declares a ``Content-Type`` that is not audio."""


def _check_upload_type(request: Request) -> None:
    declared = request.headers.get("content-type")
    if declared is not None and not declared.strip().lower().startswith(UPLOAD_TYPES):
        raise UploadNotAudio(
            f"an upload of Content-Type {declared!r} is not audio: send the recording as "
            "audio/wav (or another audio/* type)"
        )


def check_upload(request: Request, limit: int = MAX_UPLOAD_BYTES) -> None:
    """The checks of an upload that need only its headers: :class:`UploadNotAudio` for a
    declared non-audio type (answer 415), :class:`UploadTooLarge` for a declared size over
    ``limit`` (answer 413)."""
    _check_upload_type(request)
    _check_declared_size(request, limit)


async def read_upload(request: Request, limit: int = MAX_UPLOAD_BYTES) -> bytes:
    """An audio upload's bytes, checked as the live page's are: :class:`UploadNotAudio` for
    a declared non-audio type (answer 415), :class:`UploadTooLarge` over ``limit`` bytes,
    refused before it is read in full (answer 413). Decoding it is the caller's business;
    so is holding an :class:`UploadSlots` slot while it reads and decodes."""
    check_upload(request, limit)
    return await _read_capped(request, limit)


def local_app(routes: list, access: AccessPolicy | None = None, lifespan=None) -> Starlette:
    """A page's app: ``routes``, the shared ``/static`` files, and the checks of
    :mod:`voicereward.live.access` in front of everything (default: a server on 127.0.0.1,
    no token). The live trainer and ``voicereward record`` are both built by it."""
    return Starlette(
        routes=[*routes, Mount("/static", StaticFiles(directory=STATIC_DIR), name="static")],
        lifespan=lifespan,
        middleware=[Middleware(AccessMiddleware, policy=access or AccessPolicy())],
    )


def server_config(app: Starlette, host: str, port: int, limits: ConnectionLimits | None = None):
    """The ``uvicorn.Config`` of a page: uvicorn's h11 protocol guarded by
    :mod:`voicereward.live.connections` (deadlines for heads and bodies, connection caps),
    uvicorn's own keep-alive timeout, head size limit and backlog, and a log that drops
    repeated lines."""
    import uvicorn

    limits = (limits or ConnectionLimits()).fitted_to_descriptors()
    config = uvicorn.Config(
        app,
        host=host,
        port=port,
        log_level="warning",
        http=guarded_protocol(limits),
        ws="none",  # no WebSocket route; the access middleware refuses the scope anyway
        timeout_keep_alive=limits.keep_alive_seconds,
        h11_max_incomplete_event_size=limits.max_header_bytes,
        backlog=limits.backlog,
        # not uvicorn's limit_concurrency: see voicereward.live.connections
    )
    quiet_repeats()  # after Config, which (re)configures uvicorn's loggers
    return config


def run_app(app: Starlette, host: str, port: int, limits: ConnectionLimits | None = None) -> None:
    """Serve ``app`` with uvicorn until Ctrl+C (see :func:`server_config`)."""
    import uvicorn

    uvicorn.Server(server_config(app, host, port, limits)).run()


def create_app(
    session: LiveSession,
    max_upload_bytes: int = MAX_UPLOAD_BYTES,
    access: AccessPolicy | None = None,
    max_uploads: int = MAX_CONCURRENT_UPLOADS,
) -> Starlette:
    """The Starlette app serving ``session``; it starts the session's training thread on
    startup and stops it (saving the state) on shutdown.

    :param access: who may use it (default: a server on 127.0.0.1, no token)
    :param max_uploads: uploads read and decoded at once; more are refused with 429
    """
    slots = UploadSlots(max_uploads)
    # the session's checks of an upload that need no body (LiveSession: the step waits, the
    # caps leave room); a session without it is judged once its upload is decoded
    precheck = getattr(session, "admit_upload", None)

    @lru_cache(maxsize=256)
    def png_of(index: int) -> bytes:
        buffer = io.BytesIO()
        Image.fromarray(session.image(index)).save(buffer, format="PNG")
        return buffer.getvalue()

    async def page(request: Request) -> Response:
        return FileResponse(STATIC_DIR / "index.html")

    async def state(request: Request) -> Response:
        return JSONResponse(session.snapshot(), headers={"Cache-Control": "no-store"})

    async def image(request: Request) -> Response:
        try:
            data = png_of(request.path_params["index"])
        except IndexError:
            return _error("no such image", 404)
        return Response(data, media_type="image/png", headers={"Cache-Control": "max-age=3600"})

    async def feedback(request: Request) -> Response:
        arrival = time.monotonic()  # what the page's ages (recorded_ms_ago...) count back from
        # everything that needs no body is judged first, the body is read last
        try:
            _check_upload_type(request)
        except UploadNotAudio as exc:
            return _error(str(exc), 415)
        try:
            step = _step_of(request)
            timing = UploadTiming.from_query(arrival, request.query_params)
            _check_declared_size(request, max_upload_bytes)
            if precheck is not None:
                precheck(step)
            async with slots.slot():
                body = await _read_capped(request, max_upload_bytes)
                result = await run_in_threadpool(session.give_feedback, step, body, timing)
        except UploadsBusy as exc:
            return _busy(exc)
        except UploadTooLarge as exc:
            return _error(str(exc), 413)
        except NotAccepted as exc:  # not the waiting step, or too many recordings
            return _error(str(exc), 409)
        except UserError as exc:  # AudioError included: not audio, empty, too long
            return _error(f"not usable as feedback: {exc}", 400)
        except ClientDisconnect:  # gone, or cut off by the body deadline: nobody to answer
            return Response(status_code=400)
        except OSError as exc:  # the audio or the event could not be written
            return write_failure(exc)
        return JSONResponse(result.to_dict())

    async def hold(request: Request) -> Response:
        try:
            return JSONResponse({"held": session.hold(_step_of(request))})
        except UserError as exc:
            return _error(str(exc), 400)

    async def skip(request: Request) -> Response:
        try:
            step = _step_of(request)
        except UserError as exc:
            return _error(str(exc), 400)
        try:
            skipped = await run_in_threadpool(session.skip, step)
        except OSError as exc:  # the skip could not be logged: the step still waits
            return write_failure(exc)
        if not skipped:
            return _error(f"step {step} is not waiting for feedback", 409)
        return JSONResponse({"skipped": step})

    async def pause(request: Request) -> Response:
        session.pause(True)
        return JSONResponse({"paused": True})

    async def resume(request: Request) -> Response:
        session.pause(False)
        return JSONResponse({"paused": False})

    @asynccontextmanager
    async def lifespan(app: Starlette):
        session.start()
        try:
            yield
        finally:
            await run_in_threadpool(session.stop)

    return local_app(
        [
            Route("/", page),
            Route("/api/state", state),
            Route("/api/image/{index:int}.png", image),
            Route("/api/feedback", feedback, methods=["POST"]),
            Route("/api/hold", hold, methods=["POST"]),
            Route("/api/skip", skip, methods=["POST"]),
            Route("/api/pause", pause, methods=["POST"]),
            Route("/api/resume", resume, methods=["POST"]),
        ],
        access,
        lifespan,
    )


def serve(
    session: LiveSession,
    host: str = "127.0.0.1",
    port: int = 8000,
    access: AccessPolicy | None = None,
    limits: ConnectionLimits | None = None,
) -> None:
    """Run the page with uvicorn until Ctrl+C; the session's state is saved on the way out.

    :param access: default :meth:`AccessPolicy.for_host` (a random token off loopback; its
        :meth:`AccessPolicy.url` is the address to open)
    :param limits: timeouts and connection caps (default :class:`ConnectionLimits`)
    """
    access = access or AccessPolicy.for_host(host)
    run_app(create_app(session, access=access), host, port, limits)
