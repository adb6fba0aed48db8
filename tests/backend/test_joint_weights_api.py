"""Live joint weights through the API: validated, applied on the next tick, kept in the spec."""

from __future__ import annotations

from fastapi.testclient import TestClient

from backend.session import Session

URL = "/api/scene/robots/Robot/joint-weights"


def test_read_and_set_joint_weights_live(client: TestClient, session: Session) -> None:
    initial = client.get(URL).json()
    assert initial["weights"]["panda_joint1"] == 1.0 and initial["locked"] == []
    changed = client.put(URL, json={"weights": {"panda_joint1": 25.0},
                                    "locked": ["panda_joint7"]})
    assert changed.status_code == 200, changed.text
    assert changed.json()["weights"]["panda_joint1"] == 25.0
    assert changed.json()["locked"] == ["panda_joint7"]
    robot = next(r for r in session.spec.robots if r.name == "Robot")
    assert robot.joint_weights is not None and robot.locked_joints == ["panda_joint7"]
    # the solver gets them: the locked joint stays still while the task runs
    before = session.frame.snapshot.q.copy()
    assert client.post("/api/run/step", json={"count": 20}).status_code == 200
    after = session.frame.snapshot.q
    assert after[6] == before[6] and abs(after - before).max() > 0.0


def test_invalid_joint_weights_change_nothing(client: TestClient) -> None:
    bad = client.put(URL, json={"weights": {"panda_joint1": 5.0, "elbow": 2.0}})
    assert bad.status_code == 422 and "elbow" in bad.json()["error"]["message"]
    zero = client.put(URL, json={"weights": 0.0})
    assert zero.status_code == 422 and "finite and > 0" in zero.json()["error"]["message"]
    assert client.put(URL, json={"locked": ["nope"]}).status_code == 422
    assert client.get(URL).json()["weights"]["panda_joint1"] == 1.0
    assert client.get("/api/scene/robots/Nobody/joint-weights").status_code == 404
