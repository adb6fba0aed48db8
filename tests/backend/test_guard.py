"""One guard for every way into the session: the Host allow-list (DNS rebinding), viser's
port answering only the app's relay, JSON nesting in request bodies."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import viser
import websockets.exceptions
import websockets.sync.client
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from backend.app import create_app
from backend.security import host_name
from backend.server import free_port
from backend.session import Session
from backend.viewer import SceneMirror
from backend.viser_guard import relay_headers
from studio.project.limits import MAX_DEPTH

REBOUND = "evil.example"


@pytest.fixture
def mirror(session: Session) -> Iterator[SceneMirror]:
    view = SceneMirror(session, port=free_port(), meshes=False)
    view.start()
    yield view
    view.close()


@pytest.mark.parametrize(
    ("header", "name"),
    [("127.0.0.1:8000", "127.0.0.1"), ("LocalHost", "localhost"), ("[::1]:80", "[::1]"),
     ("evil.example:8000", "evil.example"), ("::1", "::1")],
)
def test_host_names(header: str, name: str) -> None:
    assert host_name(header) == name


def test_a_rebound_host_is_refused_on_rest_websocket_and_viewer(
    session: Session, mirror: SceneMirror
) -> None:
    app = create_app(session, viewer_port=lambda: mirror.port)
    with TestClient(app) as client:
        rebound = {"Host": f"{REBOUND}:8000", "Origin": f"http://{REBOUND}:8000"}
        for method, path in [("GET", "/api/health"), ("POST", "/api/run/pause"),
                             ("GET", "/api/project"), ("GET", "/viewer/")]:
            answer = client.request(method, path, headers=rebound)
            assert answer.status_code == 403, path
            assert "not allowed" in answer.json()["error"]["message"]
        for path in ("/api/live", "/viewer"):
            with pytest.raises(WebSocketDisconnect) as refused, client.websocket_connect(
                f"ws://{REBOUND}:8000{path}", headers={"Origin": f"http://{REBOUND}:8000"}
            ) as ws:
                ws.receive()
            assert refused.value.code == 1008
        assert client.get("/api/health", headers={"Host": "localhost:8000"}).is_success


def test_allow_host_adds_a_name(session: Session) -> None:
    with TestClient(create_app(session, allow_hosts=["studio.lan"])) as client:
        assert client.get("/api/health", headers={"Host": "studio.lan:8000"}).is_success
        assert client.get("/api/health", headers={"Host": "other.lan"}).status_code == 403


def test_with_a_token_the_host_is_not_checked(session: Session) -> None:
    with TestClient(create_app(session, token="s3cret")) as client:
        answer = client.get("/api/health", headers={"Host": "machine.lan",
                                                    "Authorization": "Bearer s3cret"})
        assert answer.is_success


def test_viser_answers_only_the_relay(mirror: SceneMirror) -> None:
    protocol = websockets.Subprotocol(f"viser-v{viser.__version__}")
    url = f"ws://127.0.0.1:{mirror.port}"
    for headers in ({"Origin": "http://evil.example"}, {}):  # a web page; a local process
        with pytest.raises(websockets.exceptions.InvalidStatus) as refused:
            websockets.sync.client.connect(url, subprotocols=[protocol],
                                           additional_headers=headers, open_timeout=10)
        assert refused.value.response.status_code == 403
    with websockets.sync.client.connect(url, subprotocols=[protocol], open_timeout=10,
                                        additional_headers=relay_headers()) as relay:
        assert relay.recv(timeout=10)


def test_json_bodies_nested_too_deep_are_refused(client: TestClient) -> None:
    deep = "[" * (MAX_DEPTH + 1) + "]" * (MAX_DEPTH + 1)
    for body in (deep, "[" * 100_000 + "]" * 100_000, '{"a":' * 5000 + "1" + "}" * 5000):
        answer = client.post("/api/project/validate", content=body,
                             headers={"Content-Type": "application/json"})
        assert answer.status_code == 400
        assert "deeper than" in answer.json()["error"]["message"]
    brackets_in_strings = '{"name": "' + "[" * 500 + '"}'
    answer = client.post("/api/project/validate", content=brackets_in_strings,
                         headers={"Content-Type": "application/json"})
    assert answer.status_code == 200
