"""projects/avoid_obstacle: 20 s, the box crosses the workspace, no pair comes within its
safety distance, the line is exact while the box is away and the report says how far it
gave way while the box passed."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from studio.project.io import open_project
from studio.run import run_application

PROJECT = Path(__file__).resolve().parents[2] / "projects" / "avoid_obstacle"


@pytest.fixture(scope="module")
def report() -> dict[str, Any]:
    app = open_project(PROJECT)
    return run_application(app, 20.0, project_name="avoid_obstacle").report


def test_no_pair_comes_closer_than_its_safety_distance(report: dict[str, Any]) -> None:
    collisions = report["collisions"]
    assert collisions["violations"] == 0
    assert set(collisions["pairs"]) == {"hand_box", "forearm_box", "elbow_box", "hand_self"}
    for name, pair in collisions["pairs"].items():
        assert pair["violations"] == 0, name
        assert pair["min_distance"] >= pair["d_s"] - 1e-3, name
    # the box did come close: the pairs were active
    assert collisions["pairs"]["hand_box"]["inside_s"] > 1.0
    assert collisions["min_distance"] == pytest.approx(0.03, abs=1e-3)
    assert collisions["overflow_ticks"] == 0


def test_line_is_exact_while_the_box_is_away_and_gives_way_while_it_passes(
    report: dict[str, Any],
) -> None:
    line = report["collisions"]["gave_way"]["CC_TraceLine"]
    # per unit kind: the line's position [m] and its orientation [rad], never one norm
    assert set(line["by_unit"]) == {"m", "rad"} and "rms_error_outside" not in line
    for unit in ("m", "rad"):
        assert line["by_unit"][unit]["rms_error_outside"] < 1e-3, unit
    assert line["by_unit"]["m"]["max_error"] > 0.01  # it had to give way
    assert line["inside_s"] > 1.0
    assert report["finite"]
