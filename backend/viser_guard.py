"""viser answers only the app's relay: a secret every connection to its port must carry.

viser has no authentication: any local process, or any page in a local browser (a
cross-origin WebSocket), could connect to its port and drag objects of the session. Once
:func:`guard_viser` ran, the websockets server viser starts refuses (HTTP 403) every
request, WebSocket or page, without the header ``X-Itasc-Relay: SECRET``, where SECRET is
random per process and known only to the relay in :mod:`backend.viewer_proxy`, which sits
behind the app's guard (token, Host allow-list, same origin). So there is one way into the
3D view, and it is guarded like the API.

The hook wraps the ``serve`` function that viser's module calls (its ``process_request``
runs the check first), for viser's module only: other websockets servers are untouched.
"""

from __future__ import annotations

import hmac
import http
import secrets
import threading
import types
from collections.abc import Callable
from typing import Any

import websockets
import websockets.asyncio.server
from websockets.datastructures import Headers
from websockets.http11 import Request, Response

#: The header the relay sends, and its value (random per process).
RELAY_HEADER = "X-Itasc-Relay"
RELAY_SECRET = secrets.token_urlsafe(32)

_lock = threading.Lock()
_installed = False


def relay_headers() -> dict[str, str]:
    """The headers the relay adds to its connection to viser."""
    return {RELAY_HEADER: RELAY_SECRET}


def from_relay(request: Request) -> bool:
    """Whether a request to viser's port carries the relay's secret."""
    given = request.headers.get(RELAY_HEADER)
    return given is not None and hmac.compare_digest(given.encode(), RELAY_SECRET.encode())


def _refused() -> Response:
    body = b"the 3D view is served through the studio's /viewer/ only\n"
    headers = Headers([("Content-Type", "text/plain"), ("Content-Length", str(len(body)))])
    return Response(http.HTTPStatus.FORBIDDEN, "Forbidden", headers, body)


def _guarded_serve(original: Callable[..., Any]) -> Callable[..., Any]:
    def serve(*args: Any, process_request: Callable[..., Any] | None = None,
              **kwargs: Any) -> Any:
        def check(connection: Any, request: Request) -> Any:
            if not from_relay(request):
                return _refused()
            return process_request(connection, request) if process_request else None

        return original(*args, process_request=check, **kwargs)

    return serve


def guard_viser() -> None:
    """Make the viser servers started from now on answer only the relay (idempotent)."""
    global _installed
    with _lock:
        if _installed:
            return
        from viser.infra import _infra

        server_module = types.SimpleNamespace(
            **{k: getattr(websockets.asyncio.server, k) for k in dir(websockets.asyncio.server)
               if not k.startswith("__")}
        )
        server_module.serve = _guarded_serve(websockets.asyncio.server.serve)
        asyncio_module = types.SimpleNamespace(server=server_module)
        shim = types.SimpleNamespace(
            **{k: getattr(websockets, k) for k in ("exceptions", "datastructures")},
            asyncio=asyncio_module,
        )
        _infra.websockets = shim  # type: ignore[attr-defined,assignment]
        _installed = True


__all__ = ["RELAY_HEADER", "from_relay", "guard_viser", "relay_headers"]
