"""The sweep routes: parameters with units and bounds, bad input refused before any run,
a sweep on Ray streamed into its status while the live session keeps running."""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any

import pytest
from fastapi.testclient import TestClient

pytest.importorskip("ray")

from backend.app import create_app
from backend.session import Session
from tests.backend.conftest import TRACE_LINE


@pytest.fixture(scope="module")
def module_client(tmp_path_factory: pytest.TempPathFactory) -> Iterator[TestClient]:
    """One app (and so one Ray, started by the first sweep) for the module."""
    import shutil

    project = tmp_path_factory.mktemp("sweeps") / "trace_line"
    shutil.copytree(TRACE_LINE, project)
    app = create_app(Session.open(project))
    # a loopback Host, as a browser on this machine sends (the guard refuses "testserver";
    # the conftest's per-test patch does not reach a module-scoped client)
    with TestClient(app, base_url="http://127.0.0.1") as test_client:
        yield test_client
    service = getattr(app.state, "sweeps", None)
    if service is not None:
        service.close()


def _wait(client: TestClient, sweep_id: int, timeout_s: float = 240.0) -> dict[str, Any]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        status: dict[str, Any] = client.get(f"/api/sweeps/{sweep_id}").json()
        if status["state"] not in ("starting", "running"):
            return status
        time.sleep(0.5)
    raise AssertionError(f"sweep {sweep_id} did not finish")


def test_parameters_have_units_bounds_and_paths(module_client: TestClient) -> None:
    response = module_client.post("/api/sweeps/parameters", json={})
    assert response.status_code == 200
    by_name = {p["name"]: p for p in response.json()["parameters"]}
    kp = by_name["CC_TraceLine.kp"]
    assert kp["path"] == ["constraint_controllers", 0, "kp"]
    assert (kp["unit"], kp["minimum"], kp["value"], kp["kind"]) == ("1/s", 0.0, 10.0, "number")
    assert by_name["rate_hz"]["exclusiveMinimum"] == 0
    assert by_name["solver.type"]["options"] == ["wdls", "weighted_qp", "cascade_qp"]
    refused = module_client.post("/api/sweeps/parameters", json={"project": {"name": ""}})
    assert refused.status_code == 422


@pytest.mark.parametrize(
    ("params", "message"),
    [
        (["CC_TraceLine.kpp=1,2"], "closest are CC_TraceLine.kp"),
        (["CC_TraceLine.kp=1,-2"], "must not be negative"),
        (["CC_TraceLine.kp=3:1:0"], "empty"),
        (["CC_TraceLine.kp=normal(1;2)"], "normal(mu,sigma)"),
    ],
)
def test_bad_input_is_refused_before_any_run(
    module_client: TestClient, params: list[str], message: str
) -> None:
    response = module_client.post("/api/sweeps", json={"params": params, "duration": 0.2})
    assert response.status_code == 422
    assert message in response.json()["error"]["message"]


def test_a_sweep_of_the_draft_streams_rows_while_the_session_runs(
    module_client: TestClient,
) -> None:
    draft = module_client.get("/api/project").json()
    draft["constraint_controllers"][0]["trajectory"]["speed"] = 0.05  # the draft, not the file
    assert module_client.post("/api/run/start").status_code in (200, 202)
    started = module_client.post("/api/sweeps", json={
        "project": draft, "params": ["CC_TraceLine.kp=1,3,10,30"], "duration": 0.5,
        "workers": 2,
    })
    assert started.status_code == 202, started.text
    sweep_id = started.json()["id"]
    conflict = module_client.post("/api/sweeps", json={"params": ["rate_hz=400"], "duration": 0.2})
    assert conflict.status_code == 409
    status = _wait(module_client, sweep_id)
    assert status["state"] == "done", status["error"]
    assert sorted(row["run"] for row in status["rows"]) == [0, 1, 2, 3]
    best = min(status["rows"], key=lambda row: row["objective"])
    assert status["best"]["params"] == best["params"]
    assert status["summary"]["engine"] == "ray"
    assert status["parameters"][0]["path"] == ["constraint_controllers", 0, "kp"]
    run = module_client.get("/api/run").json()
    assert run["state"] == "running"  # the live session went on beside the sweep
    assert module_client.get(f"/api/sweeps/{sweep_id + 100}").status_code == 404
