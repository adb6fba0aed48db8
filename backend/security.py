"""Access control: loopback by default, a token otherwise, closed CORS, bounded bodies.

:class:`GuardMiddleware` (pure ASGI, so it also sees WebSocket handshakes) enforces, in
order: a same-origin check (a browser page from another origin may neither call the API
nor open the live stream: CORS stays closed), the token (when one is set) on every REST call
and WebSocket, and the request body limit.
"""

from __future__ import annotations

import hmac
import ipaddress
import json
import secrets
import socket
from collections.abc import Awaitable, Callable, MutableMapping
from typing import Any
from urllib.parse import parse_qs, urlsplit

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
}
#: Paths open without the token: the landing page and the API's documentation.
PUBLIC_PATHS = frozenset({"/", "/docs", "/docs/oauth2-redirect", "/redoc", "/openapi.json"})
TOKEN_HEADER = "x-itasc-token"
#: Cookie set by the 3D view's page so that its WebSocket carries the token.
TOKEN_COOKIE = "itasc_token"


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
        max_body_bytes: int = DEFAULT_MAX_BODY_BYTES,
    ) -> None:
        self.app = app
        self.token = token
        self.max_body_bytes = max_body_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        kind = scope["type"]
        if kind not in {"http", "websocket"}:
            await self.app(scope, receive, send)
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
        await self.app(scope, receive, send)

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
