"""The 3D view through the app: viser's client at ``/viewer/``, its WebSocket proxied.

viser binds 127.0.0.1 and has no authentication of its own; it answers only connections
carrying the relay's secret (:mod:`backend.viser_guard`), which only this relay sends.
Serving its client page from the FastAPI app and relaying its WebSocket (``/viewer``, the
address viser's client derives from the page's) gives the browser one origin and one guard
(token, Host allow-list, same origin: :mod:`backend.security`). A page opened with
``?token=T`` stores the token in a same-site, HTTP-only cookie, which the browser then
sends with the client's WebSocket (browsers cannot set headers on WebSockets). The page is
viser's with the studio's embedding script (:mod:`backend.viewer.page`).
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable
from pathlib import Path

import viser
import websockets
from fastapi import FastAPI, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import HTMLResponse, RedirectResponse, Response

from backend.security import TOKEN_COOKIE, presented_token
from backend.viewer.page import embedded_page
from backend.viser_guard import relay_headers

VISER_INDEX = Path(viser.__file__).resolve().parent / "client" / "build" / "index.html"


def install_viewer_proxy(app: FastAPI, viser_port: Callable[[], int | None]) -> None:
    """Serve viser's client at ``/viewer/`` and relay ``/viewer`` WebSockets to viser."""

    @app.get("/viewer", include_in_schema=False)
    async def viewer_redirect(request: Request) -> Response:
        query = request.url.query
        return RedirectResponse("/viewer/" + (f"?{query}" if query else ""), status_code=307)

    @app.get("/viewer/", include_in_schema=False)
    async def viewer_page(request: Request) -> Response:
        if viser_port() is None or not VISER_INDEX.is_file():
            return HTMLResponse("<p>The 3D view is not running.</p>", status_code=503)
        response = HTMLResponse(embedded_page(VISER_INDEX.read_text(encoding="utf-8")))
        token = presented_token(request.scope)
        if token is not None:
            response.set_cookie(TOKEN_COOKIE, token, httponly=True, samesite="strict")
        return response

    @app.websocket("/viewer")
    async def viewer_socket(websocket: WebSocket) -> None:
        port = viser_port()
        if port is None:
            await websocket.close(code=1013, reason="the 3D view is not running")
            return
        protocols = [websockets.Subprotocol(p) for p in websocket.scope.get("subprotocols", [])]
        try:
            upstream = await websockets.connect(
                f"ws://127.0.0.1:{port}", subprotocols=protocols or None, max_size=None,
                open_timeout=10, additional_headers=relay_headers(),
            )
        except (OSError, websockets.InvalidHandshake, TimeoutError):
            await websocket.close(code=1011, reason="the 3D view does not answer")
            return
        await websocket.accept(subprotocol=upstream.subprotocol)

        async def to_browser() -> None:
            async for message in upstream:
                if isinstance(message, bytes):
                    await websocket.send_bytes(message)
                else:
                    await websocket.send_text(message)

        async def to_viser() -> None:
            while True:
                message = await websocket.receive()
                if message["type"] == "websocket.disconnect":
                    return
                if message.get("bytes") is not None:
                    await upstream.send(message["bytes"])
                elif message.get("text") is not None:
                    await upstream.send(message["text"])

        tasks = [asyncio.create_task(to_browser()), asyncio.create_task(to_viser())]
        try:
            await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        finally:
            for task in tasks:
                task.cancel()
            for task in tasks:
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await task
            await upstream.close()
            with contextlib.suppress(RuntimeError, OSError, WebSocketDisconnect):
                await websocket.close()
