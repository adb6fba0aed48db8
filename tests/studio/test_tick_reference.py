"""The control tick against trajectories recorded before the tick was made faster.

``tests/studio/data/tick_reference.npz`` holds the time series (50 Hz: ``q``, ``q̇``, every
CC's ``y``, ``yd``, errors and weights) of headless runs of ``trace_line`` (WDLS and the
weighted QP) and of ``laser_tracing`` with its skills (past the switch to the barrel task at
6 s), recorded with the code as it was before the speed work of issue 16. The batched,
allocation-free tick must reproduce them within 1e-12.

Re-record (only when a change of the *results* is intended and reviewed):
``.venv/bin/python tests/studio/test_tick_reference.py``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from studio.project.io import open_project
from studio.run import run_application
from studio.skills.project import load_project_skills

REPOSITORY = Path(__file__).resolve().parents[2]
REFERENCE = Path(__file__).resolve().parent / "data" / "tick_reference.npz"
TOLERANCE = 1e-12
#: case -> (project, solver or None for the project's own, duration [s])
CASES: dict[str, tuple[str, str | None, float]] = {
    "trace_line_wdls": ("trace_line", None, 2.0),
    "trace_line_weighted_qp": ("trace_line", "weighted_qp", 1.0),
    "laser_tracing": ("laser_tracing", None, 8.0),
}


def record(case: str) -> tuple[list[str], np.ndarray]:
    """The 50 Hz time series of ``case`` (its header and its rows)."""
    project, solver, duration = CASES[case]
    directory = REPOSITORY / "projects" / project
    app = open_project(directory, solver=solver)
    skills = load_project_skills(directory, app)
    result = run_application(
        app, duration, project_name=project, skills=skills, series_rate_hz=50.0
    )
    return list(result.series_header), np.array(result.series, dtype=float)


@pytest.mark.parametrize("case", list(CASES))
def test_tick_reproduces_the_recorded_trajectory(case: str) -> None:
    reference = np.load(REFERENCE)
    header, series = record(case)
    assert header == [str(name) for name in reference[f"{case}:header"]]
    expected = reference[f"{case}:series"]
    assert series.shape == expected.shape
    np.testing.assert_allclose(series, expected, rtol=0.0, atol=TOLERANCE)


if __name__ == "__main__":
    arrays: dict[str, np.ndarray] = {}
    for name in CASES:
        names, rows = record(name)
        arrays[f"{name}:header"] = np.array(names)
        arrays[f"{name}:series"] = rows
    np.savez_compressed(REFERENCE, **arrays)  # type: ignore[arg-type]
    print(f"wrote {REFERENCE}")
