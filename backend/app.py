"""The FastAPI application factory: routers, live stream, errors, guard, landing page."""

from __future__ import annotations

import html
import os
from collections.abc import AsyncIterator, Callable, Sequence
from contextlib import AbstractAsyncContextManager, asynccontextmanager
from pathlib import Path
from typing import Protocol

from fastapi import APIRouter, FastAPI, Request, WebSocket
from fastapi.responses import FileResponse, HTMLResponse, Response
from fastapi.staticfiles import StaticFiles

import backend
from backend.errors import install_error_handlers
from backend.live import FrameEncoder, serve_live
from backend.routes import collisions as collision_routes
from backend.routes import (
    elements,
    packages,
    project,
    run,
    skills,
    start_pose,
    studio,
    sweeps,
    teaching,
)
from backend.routes import joint_weights as joint_weight_routes
from backend.routes import replay as replay_routes
from backend.routes import robots as robot_routes
from backend.routes import viewer as viewer_routes
from backend.security import (
    DEFAULT_MAX_BODY_BYTES,
    TOKEN_COOKIE,
    GuardMiddleware,
    presented_token,
)
from backend.server import warm_routes
from backend.session import Session
from backend.viewer_proxy import install_viewer_proxy


class Service(Protocol):
    """Something that runs beside the app (the viser mirror): started and stopped with it."""

    def start(self) -> None:
        """Start (non-blocking)."""

    def close(self) -> None:
        """Stop and release resources."""


#: The built browser studio (``npm run build`` in ``frontend/``; scripts/run builds it).
#: ``ITASC_FRONTEND_DIST`` points it elsewhere (a build kept apart from ``frontend/dist``).
FRONTEND_DIST = Path(
    os.environ.get("ITASC_FRONTEND_DIST")
    or Path(__file__).resolve().parent.parent / "frontend" / "dist"
)


def landing_page(project: str, viewer_url: str | None, proxied: bool) -> str:
    """The page at ``/`` until the front end exists: links to the API docs and the 3D view."""
    viewer = ""
    if proxied:
        viewer = '<li><a href="/viewer/">3D view</a> (viser, through this server)</li>'

    if viewer_url:
        viewer += (
            f'<li><a href="{html.escape(viewer_url)}">3D view, direct</a> '
            "(viser on 127.0.0.1 only)</li>"
        )
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>iTaSC Studio</title></head>
<body style="font-family: sans-serif; max-width: 40em; margin: 2em auto">
<h1>iTaSC Studio</h1>
<p>Project <b>{html.escape(project)}</b>. The browser studio is not built: run
<code>scripts/run</code> (it builds it), or <code>npm ci &amp;&amp; npm run build</code> in
<code>frontend/</code>, then reload. Meanwhile:</p>
<ul>
<li><a href="/docs">REST API (OpenAPI docs)</a></li>
{viewer}
<li>live stream: WebSocket <code>/api/live?rate=30</code></li>
</ul>
</body></html>
"""


def create_app(
    session: Session,
    *,
    token: str | None = None,
    max_body_bytes: int = DEFAULT_MAX_BODY_BYTES,
    viewer_url: str | None = None,
    viewer_port: Callable[[], int | None] | None = None,
    services: Sequence[Service] = (),
    frontend_dir: Path | None = FRONTEND_DIST,
    allow_hosts: Sequence[str] = (),
) -> FastAPI:
    """Build the ASGI app serving ``session``.

    The session's runner thread (and each service) starts with the app's lifespan and stops
    with it.

    Args:
        session: the open project.
        token: when given, required on every REST call and WebSocket.
        max_body_bytes: request bodies above this size are refused (413).
        viewer_url: the 3D view's own address, linked from ``/``.
        viewer_port: the port of the viser server (or None while it is not running): when
            given, its client is served at ``/viewer/`` and its WebSocket relayed.
        services: started after the session, closed before it.
        frontend_dir: the built browser studio, served at ``/`` (its ``assets/`` at
            ``/assets``); without a built ``index.html`` there, ``/`` is a page saying how
            to build it.
        allow_hosts: host names answered to besides 127.0.0.1, localhost and [::1] when
            there is no token (the guard refuses others: DNS rebinding).
    """

    app = FastAPI(
        title="iTaSC Studio",
        version=backend.__version__,
        description="Live iTaSC engine sessions: run control, live edits, the project, "
        "and a WebSocket stream at `/api/live`. Errors are "
        '`{"error": {"code", "message", "path"}}`. When the server was started with a token, '
        "send it as `Authorization: Bearer TOKEN` (or `?token=TOKEN` on the WebSocket).",
        lifespan=session_lifespan(session, services),
    )
    app.state.session = session
    install_error_handlers(app)
    for router in ROUTERS:
        app.include_router(router)
    replay_routes.record(session)  # every run is recorded from now on
    install_live_stream(app, session)
    if viewer_port is not None:
        install_viewer_proxy(app, viewer_port)
    install_frontend(app, frontend_dir,
                     landing_page(session.spec.name, viewer_url, viewer_port is not None))
    app.add_middleware(GuardMiddleware, token=token, max_body_bytes=max_body_bytes,
                       allow_hosts=tuple(allow_hosts))
    return app


#: The REST routers, in the order the OpenAPI docs list them.
ROUTERS: tuple[APIRouter, ...] = (
    run.router, project.router, elements.router, joint_weight_routes.router, studio.router,
    start_pose.router, packages.router, teaching.router, skills.router, sweeps.router,
    viewer_routes.router, collision_routes.router, replay_routes.router,
    robot_routes.router,
)


def session_lifespan(
    session: Session, services: Sequence[Service]
) -> Callable[[FastAPI], AbstractAsyncContextManager[None]]:
    """The app's lifespan: the session's runner, then each service, started with the app;
    closed with it in the reverse order."""

    @asynccontextmanager
    async def lifespan(_app: FastAPI) -> AsyncIterator[None]:
        await warm_routes(_app)  # before the runner: FastAPI's lazy route state, built now
        session.start()
        for service in services:
            service.start()
        try:
            yield
        finally:
            for service in reversed(services):
                service.close()
            session.close()

    return lifespan


def install_live_stream(app: FastAPI, session: Session) -> None:
    """``/api/live``: the WebSocket stream of the session (see :mod:`backend.live`)."""
    encoder = FrameEncoder()

    @app.websocket("/api/live")
    async def live(websocket: WebSocket) -> None:
        """The live stream (see :mod:`backend.live`)."""
        await serve_live(websocket, session, encoder)


def install_frontend(app: FastAPI, frontend_dir: Path | None, page: str) -> None:
    """Serve the built browser studio at ``/`` (its ``assets/`` at ``/assets``), or ``page``
    while ``frontend_dir`` has no ``index.html``; a token presented with the page is set
    as a cookie, so that its assets and fetches carry it."""
    built = frontend_dir / "index.html" if frontend_dir is not None else None
    if frontend_dir is not None and (frontend_dir / "assets").is_dir():
        app.mount("/assets", StaticFiles(directory=frontend_dir / "assets"), name="assets")

    @app.get("/", include_in_schema=False)
    async def index(request: Request) -> Response:
        if built is None or not built.is_file():
            return HTMLResponse(page)
        response: Response = FileResponse(built, headers={"Cache-Control": "no-cache"})
        token = presented_token(request.scope)
        if token is not None:
            response.set_cookie(TOKEN_COOKIE, token, httponly=True, samesite="strict")
        return response
