"""Task errors in honest units: per output with its unit and a norm per unit kind."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from studio.project.io import build_application, load_project
from studio.run import run_application
from studio.run_statistics import TaskStatistics

TRACE_LINE = Path(__file__).parents[2] / "projects" / "trace_line"


def test_errors_per_output_and_per_unit_kind() -> None:
    app = build_application(load_project(TRACE_LINE), TRACE_LINE)
    cc = app.ccs["CC_TraceLine"]  # outputs x, y, z [m], rx, ry, rz [rad]
    stats = TaskStatistics(cc)
    errors = [np.array([0.3, 0.0, 0.4, 0.0, 0.1, 0.0]), np.array([0.0, 0.6, 0.8, 2.0, 0.0, 0.0])]
    for error in errors:
        cc.error = error
        stats.record()
    cc.deactivate()
    cc.error = np.full(6, 100.0)
    stats.record()  # not counted: the CC is off
    report = stats.report(rate_hz=500.0)
    assert math.isclose(report["active_s"], 2 / 500)
    assert "rms_error" not in report  # metres and radians are never summed
    z = report["outputs"]["z"]
    assert z["unit"] == "m" and z["max_error"] == 0.8 and z["final_error"] == 0.8
    assert z["rms_error"] == pytest.approx(math.sqrt((0.4**2 + 0.8**2) / 2))
    assert report["outputs"]["rx"]["unit"] == "rad"
    metres, radians = report["by_unit"]["m"], report["by_unit"]["rad"]
    assert metres["max_error"] == pytest.approx(1.0)  # ‖(0, 0.6, 0.8)‖, not ‖(…, 2.0)‖
    assert metres["final_error"] == pytest.approx(1.0)
    assert metres["rms_error"] == pytest.approx(math.sqrt((0.25 + 1.0) / 2))
    assert radians["max_error"] == pytest.approx(2.0) and radians["final_error"] == 2.0
    assert radians["rms_error"] == pytest.approx(math.sqrt((0.01 + 4.0) / 2))


def test_a_single_unit_task_keeps_its_figures_at_the_top() -> None:
    keep = Path(__file__).parents[2] / "projects" / "keep_distance"
    app = build_application(load_project(keep), keep)
    report = run_application(app, 0.1).report
    for task in report["tasks"].values():
        assert len(task["by_unit"]) == 1
        (errors,) = task["by_unit"].values()
        assert task["max_error"] == errors["max_error"]
        assert task["rms_error"] == errors["rms_error"]
