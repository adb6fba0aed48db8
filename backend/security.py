"""Access control: loopback by default, a token otherwise, closed CORS, bounded bodies.

:class:`GuardMiddleware` (pure ASGI, so it also sees WebSocket handshakes) enforces, in
order, on every REST call, WebSocket and the 3D view's relay:

1. without a token, a **Host allow-list** (``127.0.0.1``, ``localhost``, ``[::1]`` and the
   names given with ``--allow-host``): a page on ``evil.example`` whose name was rebound to
   127.0.0.1 sends ``Host: evil.example:PORT`` and is refused (DNS rebinding);
2. a same-origin check (a browser page from another origin may neither call the API nor
   open the live stream: CORS stays closed);
3. the token (when one is set);
4. the request body limit, and for JSON bodies a nesting limit
   (:data:`studio.project.limits.MAX_DEPTH`; 400 beyond it).
"""

from __future__ import annotations

import hmac
import ipaddress
import json
import secrets
import socket
from collections.abc import Awaitable, Callable, Iterable, MutableMapping
from typing import Any
from urllib.parse import parse_qs, urlsplit

from studio.project.limits import MAX_DEPTH, json_depth

Scope = MutableMapping[str, Any]
Message = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]
ASGIApp = Callable[[Scope, Receive, Send], Awaitable[None]]

#: Largest request body accepted by default [bytes].
DEFAULT_MAX_BODY_BYTES = 1 << 20
#: Routes that take larger bodies [bytes]: task-package uploads (packages are limited to
#: 10 MB unpacked; the route checks the file itself, this leaves room for the multipart form).
LARGE_BODY_PATHS: dict[str, int] = {
    path: 11 << 20
    for path in ("/api/packages/import", "/api/packages/inspect", "/api/packages/check")
} | {"/api/robots/upload": 65 << 20}  # robot zips: 64 MB (studio.robots.upload)
#: Paths open without the token: the landing page and the API's documentation.
PUBLIC_PATHS = frozenset({"/", "/docs", "/docs/oauth2-redirect", "/redoc", "/openapi.json"})
TOKEN_HEADER = "x-itasc-token"
#: Media type whose bodies are checked for their JSON nesting.
JSON_TYPE = "application/json"
#: Cookie set by the 3D view's page so that its WebSocket carries the token.
TOKEN_COOKIE = "itasc_token"


#: Host names a server without a token answers to (more with ``--allow-host``).
LOOPBACK_NAMES = ("127.0.0.1", "localhost", "[::1]")


def host_name(host_header: str) -> str:
    """The name of a ``Host`` header without its port, lower case (``[::1]`` kept bracketed)."""
    host = host_header.strip().lower()
    if host.startswith("["):
        return host[: host.find("]") + 1] if "]" in host else host
    return host.rsplit(":", 1)[0] if host.count(":") == 1 else host


def normal_host(name: str) -> str:
    """A name of the allow-list as :func:`host_name` gives it (``::1`` → ``[::1]``)."""
    name = name.strip().lower()
    if ":" in name and not name.startswith("["):
        return f"[{name}]"
    return name


def is_loopback(host: str) -> bool:
    """Whether ``host`` (an address or a name) only ever means this machine."""
    if host in {"localhost", "localhost.localdomain"}:
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        pass
    try:
        addresses = {info[4][0] for info in socket.getaddrinfo(host, None)}
    except OSError:
        return False
    return bool(addresses) and all(
        ipaddress.ip_address(str(a).split("%")[0]).is_loopback for a in addresses
    )


def resolve_token(host: str, token: str | None) -> tuple[str | None, bool]:
    """The token to enforce for a server bound to ``host``, and whether it was generated.

    A given token is always enforced. Without one, a loopback host needs none; any other
    host gets a random one (to be printed for the user).
    """
    if token:
        return token, False
    if is_loopback(host):
        return None, False
    return secrets.token_urlsafe(24), True


def _header(scope: Scope, name: bytes) -> str | None:
    for key, value in scope.get("headers", ()):
        if key == name:
            return bytes(value).decode("latin-1")
    return None


def presented_token(scope: Scope) -> str | None:
    """The token a request carries: ``Authorization: Bearer T``, ``X-Itasc-Token``,
    ``?token=T`` or the ``itasc_token`` cookie (the last two for browsers' WebSockets,
    which cannot set headers)."""
    authorization = _header(scope, b"authorization")
    if authorization and authorization.lower().startswith("bearer "):
        return authorization[7:].strip()
    direct = _header(scope, TOKEN_HEADER.encode())
    if direct:
        return direct.strip()
    query = parse_qs(bytes(scope.get("query_string", b"")).decode("latin-1"))
    values = query.get("token")
    if values:
        return values[0]
    cookies = _header(scope, b"cookie")
    if cookies:
        for part in cookies.split(";"):
            key, _, value = part.strip().partition("=")
            if key == TOKEN_COOKIE and value:
                return value
    return None


def same_origin(scope: Scope) -> bool:
    """False when a browser sends an ``Origin`` other than the server's own."""
    origin = _header(scope, b"origin")
    if origin is None:
        return True  # not a browser's cross-origin request
    host = _header(scope, b"host")
    return host is not None and urlsplit(origin).netloc.lower() == host.lower()


class GuardMiddleware:
    """Origin check, token check and body size limit in front of the whole app."""

    def __init__(
        self, app: ASGIApp, *, token: str | None = None,
        max_body_bytes: int = DEFAULT_MAX_BODY_BYTES, allow_hosts: Iterable[str] = (),
    ) -> None:
        self.app = app
        self.token = token
        self.max_body_bytes = max_body_bytes
        self.allowed_hosts = frozenset(normal_host(h) for h in (*LOOPBACK_NAMES, *allow_hosts))

    def host_refused(self, scope: Scope) -> str | None:
        """Why the request's ``Host`` is refused (None: allowed, or a token guards)."""
        if self.token is not None:
            return None
        host = _header(scope, b"host")
        name = host_name(host) if host is not None else ""
        if name in self.allowed_hosts:
            return None
        return (f"host {name[:100]!r} is not allowed (a DNS rebinding attack?); start the "
                "server with --allow-host NAME to answer to that name")

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        kind = scope["type"]
        if kind not in {"http", "websocket"}:
            await self.app(scope, receive, send)
            return
        refused = self.host_refused(scope)
        if refused is not None:
            await self._refuse(scope, send, 403, "forbidden", refused)
            return
        if not same_origin(scope):
            await self._refuse(scope, send, 403, "forbidden", "cross-origin requests are refused")
            return
        if self.token is not None and scope.get("path", "") not in PUBLIC_PATHS:
            given = presented_token(scope)
            if given is None or not hmac.compare_digest(given.encode(), self.token.encode()):
                await self._refuse(scope, send, 401, "unauthorized",
                                   "a valid token is required (Authorization: Bearer TOKEN)")
                return
        if kind == "http":
            limit = LARGE_BODY_PATHS.get(scope.get("path", ""), self.max_body_bytes)
            length = _header(scope, b"content-length")
            if length is not None:
                try:
                    too_large = int(length) > limit
                except ValueError:
                    too_large = True
                if too_large:
                    await self._refuse(scope, send, 413, "too_large",
                                       f"request bodies are limited to {limit} bytes")
                    return
            else:
                receive = self._limited(receive, limit)
            media = (_header(scope, b"content-type") or "").split(";")[0].strip().lower()
            if media == JSON_TYPE:
                body, receive = await self._buffered(receive)
                if body is not None and json_depth(body) > MAX_DEPTH:
                    await self._refuse(scope, send, 400, "bad_request",
                                       f"JSON nested deeper than {MAX_DEPTH} levels")
                    return
        await self.app(scope, receive, send)

    @staticmethod
    async def _buffered(receive: Receive) -> tuple[bytes | None, Receive]:
        """The whole (size-limited) body, and a ``receive`` that replays it (None: the
        client went away first)."""
        parts: list[bytes] = []
        while True:
            message = await receive()
            if message["type"] != "http.request":
                first: Message | None = message
                break
            parts.append(bytes(message.get("body", b"")))
            if not message.get("more_body", False):
                first = None
                break
        body = b"".join(parts)
        replayed = False

        async def replay() -> Message:
            nonlocal replayed
            if not replayed:
                replayed = True
                if first is not None:
                    return first
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        return (None if first is not None else body), replay

    @staticmethod
    def _limited(receive: Receive, limit: int) -> Receive:
        """A ``receive`` that cuts a body without Content-Length at ``limit`` bytes."""
        seen = 0

        async def limited_receive() -> Message:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > limit:
                    # the app sees a disconnect; the client gets no answer
                    return {"type": "http.disconnect"}
            return message

        return limited_receive

    async def _refuse(self, scope: Scope, send: Send, status: int, code: str, text: str) -> None:
        if scope["type"] == "websocket":
            await send({"type": "websocket.close", "code": 1008, "reason": text})
            return
        body = json.dumps({"error": {"code": code, "message": text, "path": ""}}).encode()
        headers = [(b"content-type", b"application/json"),
                   (b"content-length", str(len(body)).encode())]
        if status == 401:
            headers.append((b"www-authenticate", b"Bearer"))
        await send({"type": "http.response.start", "status": status, "headers": headers})
        await send({"type": "http.response.body", "body": body})
