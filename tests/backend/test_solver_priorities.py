"""Each solver says whether its priorities are strict or weighted; the catalogue shows it."""

from __future__ import annotations

from fastapi.testclient import TestClient

from studio.application import SOLVERS


def test_solver_classes_and_catalogue_name_their_priorities(client: TestClient) -> None:
    assert {name: s.priorities for name, s in SOLVERS.items()} == {
        "wdls": "strict", "weighted_qp": "weighted", "cascade_qp": "strict"}
    assert client.get("/api/studio/catalog").json()["solvers"] == {
        "wdls": "strict", "weighted_qp": "weighted", "cascade_qp": "strict"}
