"""Sweep parameters: names against the project's spec, values, the grid and the draws."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from studio.project.io import load_project
from studio.sweep.paths import ParameterError, ParameterIndex
from studio.sweep.plan import make_plan
from studio.sweep.values import parse_values

PROJECTS = Path(__file__).resolve().parents[3] / "projects"


@pytest.fixture(scope="module")
def uncertain() -> dict[str, Any]:
    return load_project(PROJECTS / "laser_tracing_uncertain").model_dump(mode="json")


@pytest.fixture(scope="module")
def trace_line() -> dict[str, Any]:
    return load_project(PROJECTS / "trace_line").model_dump(mode="json")


@pytest.mark.parametrize(
    ("name", "path"),
    [
        ("CC_LaserOnBarrel.weights", ("constraint_controllers", 3, "weights")),
        ("constraint_controllers.CC_LaserOnBarrel.kp", ("constraint_controllers", 3, "kp")),
        ("Barrel.uncertainty.x.truth", ("objects", 1, "uncertainty", "truth", "x")),
        ("Barrel.uncertainty.truth.y", ("objects", 1, "uncertainty", "truth", "y")),
        ("Barrel.uncertainty.x.sigma", ("objects", 1, "uncertainty", "coordinates", 0, "sigma")),
        ("solver.type", ("solver", "type")),
        ("rate_hz", ("rate_hz",)),
        ("RightArm.q[2]", ("robots", 1, "q", 2)),
        ("Barrel.base.xyz.0", ("objects", 1, "base", "xyz", 0)),
    ],
)
def test_short_and_full_names_address_the_value(
    uncertain: dict[str, Any], name: str, path: tuple[Any, ...]
) -> None:
    assert ParameterIndex(uncertain).resolve(name).path == path


def test_an_unknown_name_lists_the_closest_valid_ones(uncertain: dict[str, Any]) -> None:
    with pytest.raises(ParameterError, match=r"closest are CC_LaserOnBarrel\.kp"):
        ParameterIndex(uncertain).resolve("CC_LaserOnBarel.kp")
    with pytest.raises(ParameterError, match="addresses no value"):
        ParameterIndex(uncertain).resolve("Nothing.at.all")


def test_values_lists_ranges_and_distributions() -> None:
    assert parse_values("kp", "2,5,10", 1.0).values == (2.0, 5.0, 10.0)
    assert parse_values("kp", "0:1:5", 1.0).values == (0.0, 0.25, 0.5, 0.75, 1.0)
    np.testing.assert_allclose(parse_values("kp", "1:100:3:log", 1.0).values, [1, 10, 100])
    assert parse_values("t", "wdls,weighted_qp", "wdls").values == ("wdls", "weighted_qp")
    assert parse_values("a", "true,false", True).values == (True, False)
    assert parse_values("seed", "1,2", 7).values == (1, 2)
    distribution = parse_values("x", "normal(0.01, 0.02)", 0.0).distribution
    assert distribution is not None and (distribution.kind, distribution.a, distribution.b) == (
        "normal", 0.01, 0.02)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("1:3:0", "empty"),
        ("3:1:-2", "empty"),
        ("1:3", "lo:hi:n"),
        ("0:1:3:log", "log range needs lo, hi > 0"),
        ("normal(1)", "normal\\(mu,sigma\\)"),
        ("normal(1,-2)", "sigma must be ≥ 0"),
        ("uniform(2,1)", "lo < hi"),
        ("1,,2", "empty value"),
        ("1,x", "not a number"),
        ("", "no values"),
    ],
)
def test_malformed_values_are_refused(text: str, message: str) -> None:
    with pytest.raises(ParameterError, match=message):
        parse_values("kp", text, 1.0)


def test_grid_crossed_with_seeded_draws(uncertain: dict[str, Any]) -> None:
    assignments = ["CC_LaserOnBarrel.kp=10,20", "Barrel.uncertainty.x.truth=normal(0.01,0.02)"]
    plan = make_plan(uncertain, assignments, samples=3, seed=5)
    assert len(plan.runs) == 6
    draws = np.random.default_rng(5).normal(0.01, 0.02, 3)
    assert [run.values[0] for run in plan.runs] == [10.0] * 3 + [20.0] * 3
    np.testing.assert_allclose([run.values[1] for run in plan.runs], [*draws, *draws])
    assert make_plan(uncertain, assignments, samples=3, seed=5).runs == plan.runs
    assert make_plan(uncertain, assignments, samples=3, seed=6).runs != plan.runs
    spec = plan.spec_of(uncertain, plan.runs[4])
    assert spec["constraint_controllers"][3]["kp"] == 20.0
    assert spec["objects"][1]["uncertainty"]["truth"]["x"] == pytest.approx(draws[1])
    assert uncertain["objects"][1]["uncertainty"]["truth"]["x"] == 0.010  # a copy is changed


def test_values_outside_the_schema_stop_the_plan(trace_line: dict[str, Any]) -> None:
    with pytest.raises(ParameterError, match=r"-3\.0 is not allowed .*must not be negative"):
        make_plan(trace_line, ["CC_TraceLine.kp=1,-3"])
    with pytest.raises(ParameterError, match="greater than 0"):
        make_plan(trace_line, ["rate_hz=0,500"])
    with pytest.raises(ParameterError, match=r"solver\.type"):
        make_plan(trace_line, ["solver.type=wdls,simplex"])
    with pytest.raises(ParameterError, match="not allowed"):  # a draw below 0
        make_plan(trace_line, ["CC_TraceLine.kp=normal(1,5)"], samples=20)
    with pytest.raises(ParameterError, match="give --samples"):
        make_plan(trace_line, ["CC_TraceLine.kp=uniform(1,5)"])
    with pytest.raises(ParameterError, match="given twice"):
        make_plan(trace_line, ["CC_TraceLine.kp=1", "constraint_controllers.CC_TraceLine.kp=2"])
