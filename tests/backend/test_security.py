"""Access control: loopback by default, tokens elsewhere, closed CORS, bounded bodies."""

from __future__ import annotations

import json
from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from backend.app import create_app
from backend.security import is_loopback, resolve_token
from backend.session import Session


@pytest.fixture
def guarded(session: Session) -> Iterator[TestClient]:
    with TestClient(create_app(session, token="s3cret", max_body_bytes=2000)) as client:
        yield client


@pytest.mark.parametrize("host", ["127.0.0.1", "127.0.0.2", "::1", "[::1]", "localhost"])
def test_loopback_hosts(host: str) -> None:
    assert is_loopback(host)


@pytest.mark.parametrize("host", ["0.0.0.0", "::", "192.168.1.10", "10.0.0.1", "example.invalid"])
def test_other_hosts_are_not_loopback(host: str) -> None:
    assert not is_loopback(host)


def test_a_token_is_required_off_loopback() -> None:
    assert resolve_token("127.0.0.1", None) == (None, False)
    assert resolve_token("127.0.0.1", "given") == ("given", False)
    token, generated = resolve_token("0.0.0.0", None)
    assert generated and token is not None and len(token) >= 24
    assert resolve_token("0.0.0.0", None)[0] != token
    assert resolve_token("192.168.1.10", "mine") == ("mine", False)


def test_serve_generates_and_enforces_a_token_for_public_hosts(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """``serve --host 0.0.0.0`` builds the app with a generated token (uvicorn not started)."""
    import uvicorn

    from backend import cli, viewer
    from studio.cli import build_parser

    seen: dict[str, object] = {}

    def fake_run(app: object, **kwargs: object) -> None:
        seen.update(kwargs, app=app)

    monkeypatch.setattr(uvicorn, "run", fake_run)
    monkeypatch.setattr(viewer.SceneMirror, "start", lambda self: None)
    args = build_parser().parse_args(["serve", "--host", "0.0.0.0", "--no-viewer"])
    assert args.handler is cli._command_serve
    assert args.handler(args) == 0
    printed = capsys.readouterr().out
    assert seen["host"] == "0.0.0.0"
    token = printed.split("token (generated): ")[1].split()[0]
    with TestClient(seen["app"]) as client:  # type: ignore[arg-type]
        assert client.get("/api/health").status_code == 401
        headers = {"Authorization": f"Bearer {token}"}
        assert client.get("/api/health", headers=headers).status_code == 200


def test_rest_calls_need_the_token(guarded: TestClient) -> None:
    refused = guarded.get("/api/health")
    assert refused.status_code == 401
    assert refused.json()["error"]["code"] == "unauthorized"
    assert guarded.post("/api/run/start").status_code == 401
    assert guarded.get("/api/health", headers={"Authorization": "Bearer wrong"}).status_code == 401
    assert guarded.get("/api/health", headers={"Authorization": "Bearer s3cret"}).is_success
    assert guarded.get("/api/health", headers={"X-Itasc-Token": "s3cret"}).is_success
    assert guarded.get("/api/health?token=s3cret").is_success
    # the documentation stays readable
    assert guarded.get("/openapi.json").is_success and guarded.get("/").is_success


def test_the_websocket_needs_the_token(guarded: TestClient) -> None:
    with pytest.raises(WebSocketDisconnect), guarded.websocket_connect("/api/live") as ws:
        ws.receive_text()
    with guarded.websocket_connect("/api/live?token=s3cret") as ws:
        assert '"hello"' in ws.receive_text()


def test_cross_origin_requests_are_refused(client: TestClient) -> None:
    evil = {"Origin": "http://evil.example"}
    assert client.post("/api/run/start", headers=evil).status_code == 403
    assert "access-control-allow-origin" not in client.get("/api/health").headers
    same = {"Origin": "http://127.0.0.1"}
    assert client.get("/api/health", headers=same).is_success
    with pytest.raises(WebSocketDisconnect), client.websocket_connect("/api/live", headers=evil):
        pass


def test_request_bodies_are_limited(guarded: TestClient) -> None:
    headers = {"Authorization": "Bearer s3cret", "Content-Type": "application/json"}
    big = b'{"name": "' + b"x" * 5000 + b'"}'
    answer = guarded.post("/api/events", content=big, headers=headers)
    assert answer.status_code == 413 and answer.json()["error"]["code"] == "too_large"
    assert guarded.post("/api/events", json={"name": "ok"}, headers=headers).status_code == 202


@pytest.mark.parametrize(
    "path", ["/api/packages/import", "/api/packages/inspect", "/api/packages/check"]
)
def test_package_uploads_take_larger_bodies(guarded: TestClient, path: str) -> None:
    """Package routes read zips of up to 10 MB: a body over the default limit reaches the
    route (which refuses the non-zip as bad input, not as too large); elsewhere it is 413."""
    headers = {"Authorization": "Bearer s3cret"}
    files = {"file": ("task.zip", b"not a zip" * 1000, "application/zip")}
    answer = guarded.post(path, files=files, headers=headers)
    assert answer.status_code != 413 and 400 <= answer.status_code < 500, answer.text
    assert guarded.post("/api/events", files=files, headers=headers).status_code == 413


# ------------------------------------------------------------------ list lengths (AtMost)
JSON_BODY = {"Content-Type": "application/json"}


def test_a_million_gains_are_refused_before_any_work(
    session: Session, monkeypatch: pytest.MonkeyPatch
) -> None:
    """With a body limit that lets it through, a 10⁶-element kp list is a 422 naming the
    limit in one short line, and never reaches the runner; with the default limit it is 413."""
    from backend.routes import elements

    def must_not_run(*_args: object, **_kwargs: object) -> None:
        raise AssertionError("the live edit was built from a refused list")

    monkeypatch.setattr(elements, "set_task_parameters", must_not_run)
    body = json.dumps({"kp": [1.0] * 1_000_000})
    with TestClient(create_app(session, max_body_bytes=16 << 20)) as client:
        answer = client.patch("/api/tasks/CC_TraceLine", content=body, headers=JSON_BODY)
        assert answer.status_code == 422, answer.text
        error = answer.json()["error"]
        assert error["path"] == "body.kp"
        assert error["message"] == "body.kp: Value error, at most 1000 values, got 1000000"
    with TestClient(create_app(session)) as client:
        answer = client.patch("/api/tasks/CC_TraceLine", content=body, headers=JSON_BODY)
        assert answer.status_code == 413


@pytest.mark.parametrize(("method", "path", "body", "field"), [
    ("PATCH", "/api/tasks/CC_TraceLine", {"weights": [1.0] * 1001}, "body.weights"),
    ("PATCH", "/api/tasks/CC_TraceLine", {"setpoint": [0.0] * 1001}, "body.setpoint"),
    ("PATCH", "/api/tasks/CC_TraceLine", {"trajectory": {str(i): 1 for i in range(1001)}},
     "body.trajectory"),
    # an integer beyond a float: math.isfinite overflowed (a 500) before bounded_data
    ("PATCH", "/api/tasks/CC_TraceLine", {"trajectory": {"speed": 10**400}}, "body.trajectory"),
    ("PUT", "/api/scene/robots/Robot/joint-weights", {"weights": [1.0] * 1001}, "body.weights"),
    ("PUT", "/api/scene/robots/Robot/joint-weights", {"locked": ["j"] * 1001}, "body.locked"),
    ("PUT", "/api/replay/breakpoints", {"states": ["S"] * 1001}, "body.states"),
    ("POST", "/api/sweeps", {"params": ["CC_TraceLine.kp=" + "1," * 6000 + "1"]},
     "body.params.0"),
])
def test_every_list_a_request_sends_is_bounded(
    client: TestClient, method: str, path: str, body: dict[str, object], field: str
) -> None:
    answer = client.request(method, path, json=body)
    assert answer.status_code == 422, answer.text
    error = answer.json()["error"]
    assert error["path"] == field
    assert len(error["message"]) < 300


def test_the_project_formats_lists_are_bounded_before_their_entries(client: TestClient) -> None:
    """A CC with 2,000 gains, and 100,000 robots that are all invalid: one short error each
    (not one per entry)."""
    task = client.get("/api/tasks/CC_TraceLine").json()["spec"]
    answer = client.put("/api/tasks/CC_TraceLine", json={**task, "kp": [1.0] * 2000})
    assert answer.status_code == 422
    assert "at most 1000 values, got 2000" in answer.json()["error"]["message"]
    project = client.get("/api/project").json()
    answer = client.post("/api/project/validate", json={**project, "robots": [{}] * 100_000})
    assert answer.status_code == 200 and not answer.json()["valid"]
    errors = answer.json()["errors"]
    assert len(errors) == 1 and len(errors[0]) < 300, errors  # the list's or the text's limit


def test_long_messages_to_the_live_stream_are_ignored(client: TestClient) -> None:
    """A 200 KB message nested 200,000 deep (json.loads would raise RecursionError and hold
    the event loop meanwhile) is ignored unparsed: the stream goes on."""
    assert client.post("/api/run/start").is_success  # frames keep coming
    with client.websocket_connect("/api/live?rate=120") as ws:
        assert '"hello"' in ws.receive_text()
        ws.send_text("[" * 200_000)
        ws.send_text(json.dumps({"rate": 120}))
        for _ in range(20):
            assert ws.receive_text()
