"""Activation ramps keep the joint velocities continuous when a task switches on.

The laser project's right arm is switched over from its posture task to the square on the
barrel, here with the square moved 1 cm up, so that the spot is 1 cm off the trajectory when
the task switches on (with kp = 20 1/s that asks for 0.2 m/s at once). With the project's
ramps (Wy_global of the laser task 0 → 1 and of the posture 1 → 0.001 in 0.5 s) every
joint velocity changes by at most what a Panda joint can do in one tick, q̈max · dt, with
Franka's joint acceleration limits q̈max = 15, 7.5, 10, 12.5, 15, 20, 20 rad/s² (0.015 to
0.04 rad/s at 500 Hz). Switched on at once, without ramps, the same task makes them jump.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from studio.project.io import open_project
from studio.run import run_application
from studio.skills.project import load_project_skills

PROJECT = Path(__file__).resolve().parents[3] / "projects" / "laser_tracing"
PANDA_ACCELERATION = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])  # [rad/s²]
SWITCH_ON = 0.5  # [s] e_next moves the composite task on: the barrel task switches on
OFFSET = 0.01  # [m] the square is moved up by this much


def _velocity_jumps(tmp_path: Path, *, ramp: bool) -> np.ndarray:
    """Largest |Δq̇| per tick of each RightArm joint around the switch-on."""
    project = tmp_path / "laser_tracing"
    shutil.copytree(PROJECT, project)
    task_file = project / "skills" / "tasks" / "trace_on_barrel.yaml"
    text = task_file.read_text()
    for h in ("-0.04", "0.04"):
        text = text.replace(f", {h}]", f", {float(h) + OFFSET:g}]")
    if not ramp:
        text = text.replace("activate: {ramp: 0.5}", "activate: {}")
        text = text.replace("weight: 0.001, ramp: 0.5}", "weight: 0.001}")
    assert text != task_file.read_text()
    task_file.write_text(text)
    app = open_project(project)
    supervisor = load_project_skills(project, app)
    result = run_application(app, 1.5, skills=supervisor, events=[(SWITCH_ON, "e_next")],
                             series_rate_hz=app.rate_hz)
    entered = [e["time"] for e in result.report["fsm_trace"]
               if e["machine"] == "TraceOnBarrel" and "TraceSquareOnBarrel" in e["entered"]]
    assert entered == pytest.approx([SWITCH_ON])
    header = result.series_header
    data = np.array(result.series)
    columns = [i for i, name in enumerate(header) if name.startswith("qdot:RightArm.")]
    t = data[1:, 0]
    jumps = np.abs(np.diff(data[:, columns], axis=0))
    window = (t >= SWITCH_ON - 0.01) & (t <= SWITCH_ON + 0.6)
    # the laser task really pulls the spot up the 1 cm while switching on
    h = data[:, header.index("CC_LaserOnBarrel:y:h")]
    assert h[-1] - h[0] > 0.5 * OFFSET
    maxima: np.ndarray = jumps[window].max(axis=0)
    return maxima


def test_with_ramps_joint_velocities_change_within_the_acceleration_limits(
    tmp_path: Path,
) -> None:
    jumps = _velocity_jumps(tmp_path, ramp=True)
    bound = PANDA_ACCELERATION * 0.002
    assert np.all(jumps <= bound), (jumps, bound)


def test_without_ramps_joint_velocities_jump(tmp_path: Path) -> None:
    jumps = _velocity_jumps(tmp_path, ramp=False)
    bound = PANDA_ACCELERATION * 0.002
    assert np.any(jumps > 2 * bound), (jumps, bound)
