"""``warm_routes``: the app's lifespan builds FastAPI's lazy route state before the runner
starts, past the middleware (a token-protected app too), and the app serves as before."""

from __future__ import annotations

import asyncio

from fastapi.testclient import TestClient

from backend.app import create_app
from backend.server import WARM_UP_PATH, warm_routes
from backend.session import Session


def test_warm_up_reaches_the_router_past_the_token_guard(session: Session) -> None:
    app = create_app(session, token="secret")
    assert asyncio.run(warm_routes(app)) == 404  # the router's answer, not the guard's 401
    assert not session.runner.alive  # warming starts nothing


def test_the_app_serves_after_its_lifespan_warmed_it(session: Session) -> None:
    with TestClient(create_app(session), base_url="http://127.0.0.1") as client:
        assert client.get("/api/run").status_code == 200
        assert client.get(WARM_UP_PATH).status_code == 404
        assert session.runner.alive
