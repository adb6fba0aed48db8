"""The sweep objective: the default and the expression language (no eval)."""

from __future__ import annotations

import math
from typing import Any

import pytest

from studio.sweep.objective import (
    NON_FINITE_PENALTY,
    SATURATION_PENALTY,
    ObjectiveError,
    default_objective,
    parse_objective,
)


def _task(priority: int, rms: float, maximum: float, active_s: float) -> dict[str, Any]:
    """A CC's entry as run reports write it: figures per unit (here all in metres), and at
    the top too since the CC has a single unit kind."""
    errors = {"rms_error": rms, "max_error": maximum, "final_error": 0.0}
    return {"priority": priority, **errors, "active_s": active_s, "by_unit": {"m": errors}}


def _report(**changes: Any) -> dict[str, Any]:
    report: dict[str, Any] = {
        "tasks": {
            "A": _task(1, 0.004, 0.01, 3.0),
            "B": _task(1, 0.002, 0.03, 3.0),
            "C": _task(2, 0.5, 0.9, 3.0),
            "off": _task(0, 0.0, 0.0, 0.0),
        },
        "limit_saturations": {"total": 0},
        "finite": True,
        "estimation": {"Barrel.x": {"final_error": -0.0015}},
    }
    report.update(changes)
    return report


def test_default_is_the_worst_top_priority_rms_plus_penalties() -> None:
    assert default_objective(_report()) == 0.004  # A and B (priority 1, active); not C
    saturated = _report(limit_saturations={"total": 3})
    assert default_objective(saturated) == pytest.approx(0.004 + 3 * SATURATION_PENALTY)
    assert default_objective(_report(finite=False)) == pytest.approx(0.004 + NON_FINITE_PENALTY)


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("tasks.A.rms_error", 0.004),
        ("max(tasks.*.max_error)", 0.9),
        ("mean(tasks.A.rms_error, tasks.B.rms_error)", 0.003),
        ("tasks.A.rms_error + 2 * limit_saturations.total - -1", 1.004),
        ("abs(estimation[\"Barrel.x\"].final_error)", 0.0015),
        ("abs(estimation['Barrel.x'].final_error) <= 0.002", 1.0),
        ("sqrt(2 ^ 2) / 4", 0.5),
        ("finite * 10", 10.0),
        ("1 / 0", math.inf),
    ],
)
def test_expressions(text: str, value: float) -> None:
    assert parse_objective(text)(_report()) == pytest.approx(value)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("1 +", "ends too early"),
        ("__import__('os')", "unknown function"),
        ("tasks.A.rms_error; 1", "unexpected"),
        ("(1", "ends too early"),
        ("", "empty"),
    ],
)
def test_malformed_expressions(text: str, message: str) -> None:
    with pytest.raises(ObjectiveError, match=message):
        parse_objective(text)


def test_fields_the_report_lacks_and_lists_are_errors_when_evaluated() -> None:
    with pytest.raises(ObjectiveError, match=r"no tasks.D.rms_error .*A, B, C"):
        parse_objective("tasks.D.rms_error")(_report())
    with pytest.raises(ObjectiveError, match="use min, max"):
        parse_objective("tasks.*.rms_error + 1")(_report())


def test_default_takes_each_unit_apart_never_their_sum() -> None:
    mixed = {"priority": 1, "active_s": 3.0, "outputs": {}, "by_unit": {
        "m": {"rms_error": 0.004, "max_error": 0.01, "final_error": 0.0},
        "rad": {"rms_error": 0.003, "max_error": 0.02, "final_error": 0.0},
    }}
    report = _report(tasks={"mixed": mixed})
    assert default_objective(report) == pytest.approx(0.004)
