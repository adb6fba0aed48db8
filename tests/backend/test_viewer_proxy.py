"""The 3D view served through the app: viser's page at /viewer/, its WebSocket relayed."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import viser
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from backend.app import create_app
from backend.server import free_port
from backend.session import Session
from backend.viewer import SceneMirror


@pytest.fixture
def mirror(session: Session) -> Iterator[SceneMirror]:
    view = SceneMirror(session, port=free_port(), meshes=False)
    view.start()
    yield view
    view.close()


def test_viewer_page_and_socket_through_the_app(session: Session, mirror: SceneMirror) -> None:
    app = create_app(session, viewer_port=lambda: mirror.port, viewer_url=mirror.url)
    with TestClient(app) as client:
        assert 'href="/viewer/"' in client.get("/").text
        assert client.get("/viewer", follow_redirects=False).status_code == 307
        page = client.get("/viewer/")
        assert page.status_code == 200 and "<script" in page.text
        protocol = f"viser-v{viser.__version__}"
        with client.websocket_connect("/viewer", subprotocols=[protocol]) as ws:
            message = ws.receive()
            assert message.get("bytes") or message.get("text")


def test_viewer_needs_the_token_and_keeps_it_in_a_cookie(
    session: Session, mirror: SceneMirror
) -> None:
    app = create_app(session, token="s3cret", viewer_port=lambda: mirror.port)
    with TestClient(app) as client:
        assert client.get("/viewer/").status_code == 401
        with pytest.raises(WebSocketDisconnect), client.websocket_connect("/viewer") as ws:
            ws.receive()
        page = client.get("/viewer/?token=s3cret")
        assert page.status_code == 200
        assert "httponly" in page.headers["set-cookie"].lower()
        protocol = f"viser-v{viser.__version__}"
        with client.websocket_connect("/viewer", subprotocols=[protocol]) as ws:
            assert ws.receive()["type"] == "websocket.send"


def test_viewer_not_running(session: Session) -> None:
    with TestClient(create_app(session, viewer_port=lambda: None)) as client:
        assert client.get("/viewer/").status_code == 503
