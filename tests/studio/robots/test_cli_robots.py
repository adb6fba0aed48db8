"""`itasc-studio robots [--json]`: the catalogue in the terminal."""

from __future__ import annotations

import json
from collections.abc import Iterator

import pytest

from studio.cli import main
from studio.robots import entries
from studio.robots.catalogue import catalogue_sources


@pytest.fixture
def few(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    subset = {n: s for n, s in catalogue_sources().items() if n in ("ur5", "tiago", "ur_ur3")}
    monkeypatch.setattr(entries, "catalogue_sources", lambda: subset)
    entries.catalogue.cache_clear()
    yield
    entries.catalogue.cache_clear()


def test_robots_json_lists_name_dof_end_effectors_and_source(
    few: None, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["robots", "--json"]) == 0
    listed = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    assert list(listed) == ["ur5", "ur_ur3", "tiago"]  # by category (arm first), then name
    assert listed["ur5"]["dof"] == 6 and listed["ur5"]["end_effectors"][0] == "tool0"
    assert listed["ur5"]["source"] == "ur_description/urdf/ur5_robot.urdf"
    assert listed["tiago"]["mobile_base"] and listed["tiago"]["category"] == "mobile_manipulator"
    assert listed["ur_ur3"]["dof"] == 0 and "<robot> has no name" in listed["ur_ur3"]["error"]


def test_robots_prints_a_table(few: None, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["robots"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split()[:3] == ["name", "category", "DOF"]
    assert any(line.split()[:3] == ["ur5", "arm", "6"] for line in lines)
    assert any(line.startswith("ur_ur3") and "cannot be loaded" in line for line in lines)
