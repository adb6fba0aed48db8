"""GET /api/tasks: a CC's live errors come with their outputs' units and a norm per unit
kind, never one norm over metres and radians."""

from __future__ import annotations

import numpy as np
from backend_helpers import wait_for
from fastapi.testclient import TestClient

from backend.recording.format import task_to_dict
from backend.routes.elements import error_by_unit
from studio.snapshot import TaskSnapshot


def test_error_by_unit_keeps_metres_and_radians_apart() -> None:
    error = np.array([3.0, 4.0, 0.0, 1.0])
    assert error_by_unit(error, ["m", "m", "rad", "rad"]) == {"m": 5.0, "rad": 1.0}
    assert error_by_unit(error, ["m"] * 4) == {"m": float(np.sqrt(26.0))}


def test_the_live_task_reports_units_and_errors_per_unit(client: TestClient) -> None:
    client.post("/api/run/start")
    wait_for(lambda: client.get("/api/run").json()["steps"] > 20)
    client.post("/api/run/pause")
    live = client.get("/api/tasks/CC_TraceLine").json()["live"]
    assert live["outputs"] == ["x", "y", "z", "rx", "ry", "rz"]
    assert live["units"] == ["m", "m", "m", "rad", "rad", "rad"]
    error = np.asarray(live["error"])
    assert set(live["error_by_unit"]) == {"m", "rad"}
    assert live["error_by_unit"]["m"] == np.linalg.norm(error[:3])
    assert live["error_by_unit"]["rad"] == np.linalg.norm(error[3:])
    listed = {t["spec"]["name"]: t for t in client.get("/api/tasks").json()}
    assert listed["CC_TraceLine"]["live"]["units"] == live["units"]


def test_a_recorded_frame_keeps_the_units() -> None:
    z = np.zeros(2)
    task = TaskSnapshot("CC", 1, ("x", "rx"), z, z, z, z, z, True, ("m", "rad"))
    assert task_to_dict(task)["units"] == ["m", "rad"]
