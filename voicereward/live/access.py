"""Who may use the live page: requests from the page itself, and (when exposed) its token.

Modelled on Jupyter's server. Three checks, each refusing with 403 and a message:

- **Host** (against DNS rebinding: another website's name pointed at this machine): the
  ``Host`` header must name the address the server is bound to, a loopback name, or (for a
  server bound to every interface) an IP address or this machine's name.
- **Same origin** (against cross-site requests: any page the trainer visits can POST here):
  a state-changing request (anything but GET/HEAD) must carry no ``Origin`` or one equal to
  the server's own, and no ``Sec-Fetch-Site`` or ``same-origin``. Browsers send ``Origin``
  on every POST, so only non-browser clients (curl, scripts) go without.
- **Token** (only when bound to a non-loopback address): every request must carry the
  server's random token, as ``?token=`` (the printed URL; the answer then sets a cookie so
  the page's own requests carry it), the cookie, or an ``Authorization: token <t>`` header.

On a loopback address no token is asked for: only this machine can connect, and the first two
checks keep other websites out.
"""

from __future__ import annotations

import ipaddress
import secrets
import socket
from collections.abc import Awaitable, Callable, MutableMapping
from dataclasses import dataclass
from typing import Any
from urllib.parse import urlencode, urlsplit

from starlette.requests import Request
from starlette.responses import JSONResponse, RedirectResponse

LOOPBACK_NAMES = frozenset({"localhost", "127.0.0.1", "::1"})
TOKEN_COOKIE = "voicereward_token"
SAFE_METHODS = frozenset({"GET", "HEAD"})

Scope = MutableMapping[str, Any]
ASGIApp = Callable[[Scope, Callable, Callable], Awaitable[None]]


def is_loopback(host: str) -> bool:
    """Whether ``host`` (a name or an address) is this machine only."""
    name = host.strip("[]").lower()
    if name in LOOPBACK_NAMES or name.endswith(".localhost"):
        return True
    try:
        return ipaddress.ip_address(name).is_loopback
    except ValueError:
        return False


def _is_wildcard(host: str) -> bool:
    return host.strip("[]") in ("", "0.0.0.0", "::")


def _host_name(host_header: str) -> str:
    """The name in a ``Host`` header, without its port: ``[::1]:8000`` -> ``::1``."""
    value = host_header.strip().lower()
    if value.startswith("["):
        return value[1 : value.find("]")] if "]" in value else value
    return value.rsplit(":", 1)[0] if value.count(":") == 1 else value


def _is_ip(name: str) -> bool:
    try:
        ipaddress.ip_address(name)
    except ValueError:
        return False
    return True


@dataclass(frozen=True)
class AccessPolicy:
    """The checks for a server bound to ``host``.

    :param host: the address the server listens on (``--host``)
    :param token: the token every request must carry; None: no token (loopback)
    """

    host: str = "127.0.0.1"
    token: str | None = None

    @classmethod
    def for_host(cls, host: str) -> AccessPolicy:
        """No token on loopback; a fresh random token on any other address."""
        return cls(host, None if is_loopback(host) else secrets.token_urlsafe(32))

    def allows_host(self, host_header: str) -> bool:
        """Whether a request's ``Host`` header names this server."""
        name = _host_name(host_header)
        if is_loopback(name) or name == self.host.strip("[]").lower():
            return True
        if _is_wildcard(self.host):
            # bound everywhere: a rebinding attack always uses a DNS name, never a bare IP
            return _is_ip(name) or name in _machine_names()
        return False

    def refusal(self, request: Request) -> str | None:
        """Why ``request`` is refused (the 403's message), or None when it may proceed."""
        host_header = request.headers.get("host", "")
        if not self.allows_host(host_header):
            return (
                f"Host {host_header!r} is not this server's address; open the page by the "
                "address the server printed"
            )
        if request.method not in SAFE_METHODS:
            origin = request.headers.get("origin")
            if origin is not None and not _same_origin(origin, host_header):
                return f"cross-origin request from {origin!r} refused: use the page itself"
            fetch_site = request.headers.get("sec-fetch-site")
            if fetch_site is not None and fetch_site not in ("same-origin", "none"):
                return f"{fetch_site} request refused: use the page itself"
        if self.token is not None and not secrets.compare_digest(
            _token_of(request).encode(), self.token.encode()
        ):
            return (
                "this server needs its token: open the URL with ?token=... that it printed "
                "when it started (or send the header 'Authorization: token <token>')"
            )
        return None

    def url(self, host: str, port: int) -> str:
        """The address to open in a browser (with the token when there is one)."""
        shown = f"[{host}]" if ":" in host else host
        query = f"?{urlencode({'token': self.token})}" if self.token else ""
        return f"http://{shown}:{port}/{query}"


def _same_origin(origin: str, host_header: str) -> bool:
    parts = urlsplit(origin)
    return parts.scheme in ("http", "https") and parts.netloc.lower() == host_header.lower()


def _token_of(request: Request) -> str:
    """The token a request carries: query, then header, then cookie ("" when none)."""
    if "token" in request.query_params:
        return request.query_params["token"]
    scheme, _, value = request.headers.get("authorization", "").partition(" ")
    if scheme.lower() in ("token", "bearer") and value:
        return value.strip()
    return request.cookies.get(TOKEN_COOKIE, "")


def _machine_names() -> set[str]:
    names = {socket.gethostname().lower(), socket.getfqdn().lower()}
    return {n for n in names if n}


class AccessMiddleware:
    """ASGI middleware applying an :class:`AccessPolicy` to every HTTP request; lifespan
    events pass, every other scope (WebSocket) is refused unchecked."""

    def __init__(self, app: ASGIApp, policy: AccessPolicy) -> None:
        self.app, self.policy = app, policy

    async def __call__(self, scope: Scope, receive: Callable, send: Callable) -> None:
        if scope["type"] == "lifespan":  # startup and shutdown: no client involved
            await self.app(scope, receive, send)
            return
        if scope["type"] != "http":
            # no route takes a WebSocket (or any other scope): refuse it here rather than
            # let it past the checks above unchecked, should such a route ever be added
            if scope["type"] == "websocket":
                await send({"type": "websocket.close", "code": 1008, "reason": "not served"})
            return
        request = Request(scope)
        refusal = self.policy.refusal(request)
        if refusal is not None:
            await JSONResponse({"error": refusal}, status_code=403)(scope, receive, send)
            return
        if self.policy.token is not None and "token" in request.query_params:
            if request.method in SAFE_METHODS:
                # the printed URL: keep the token in a cookie, drop it from the address bar
                clean = request.url.remove_query_params("token")
                location = clean.path + (f"?{clean.query}" if clean.query else "")
                response = RedirectResponse(location, status_code=303)
                # lax, not strict: the link may be opened from another site's page
                response.set_cookie(TOKEN_COOKIE, self.policy.token, httponly=True, samesite="lax")
                await response(scope, receive, send)
                return
        await self.app(scope, receive, send)
