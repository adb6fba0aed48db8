"""The laser-tracing project: the skills sequence the tasks, the lasers trace their figures.

One 20 s run of ``projects/laser_tracing`` (with its skills, a time series of every tick) is
shared by all tests of this module.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from studio.project.io import open_project
from studio.run import RunResult, run_application
from studio.skills.project import load_project_skills

PROJECT = Path(__file__).resolve().parents[2] / "projects" / "laser_tracing"
DURATION = 20.0
RADIUS = 0.15  # [m] the barrel
CIRCLE_RADIUS = 0.1  # [m] the circle on the table
SIDE = 0.08  # [m] the square on the barrel's surface
RAMP = 0.5  # [s] the activation ramps of the task files
COMPOSITE_STATES = ["TraceFigureOnTable", "TraceFigureOnTableAndBarrel", "HoldStill"]
#: The Panda's joint acceleration limits [rad/s²] (Franka's datasheet, joints 1-7): the
#: largest change of a joint velocity in one tick is q̈max · dt (0.015-0.04 rad/s at 500 Hz).
PANDA_ACCELERATION = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])
#: task FSM -> (its constraint-controller, the states in which it must be active)
TASKS = {
    "TraceOnTable": ("CC_LaserOnTable", {"TraceCircleOnTable", "HoldStill"}),
    "TraceOnBarrel": ("CC_LaserOnBarrel", {"TraceSquareOnBarrel", "HoldStill"}),
}


@dataclass
class LaserRun:
    result: RunResult
    t: np.ndarray  # start time of every tick
    columns: dict[str, int]
    data: np.ndarray
    dt: float

    def __call__(self, name: str) -> np.ndarray:
        return self.data[:, self.columns[name]]

    @property
    def report(self) -> dict:  # type: ignore[type-arg]
        return self.result.report

    def entered(self, machine: str, state: str) -> list[float]:
        """Times at which ``machine`` entered ``state`` (from the report's fsm_trace)."""
        return [
            entry["time"]
            for entry in self.report["fsm_trace"]
            if entry["machine"] == machine and state in entry["entered"]
        ]

    def state_at(self, machine: str, states: set[str], t: float) -> str | None:
        """The last of ``states`` that ``machine`` entered at or before ``t`` (or None)."""
        current = None
        for entry in self.report["fsm_trace"]:
            if entry["machine"] != machine or entry["time"] > t:
                continue
            for state in entry["entered"]:
                if state in states:
                    current = state
            if any(state in states for state in entry["exited"]) and not any(
                state in states for state in entry["entered"]
            ):
                current = None
        return current


@pytest.fixture(scope="module")
def laser() -> LaserRun:
    app = open_project(PROJECT)
    supervisor = load_project_skills(PROJECT, app)
    assert supervisor is not None
    result = run_application(
        app, DURATION, project_name="laser_tracing", skills=supervisor, series_rate_hz=app.rate_hz
    )
    columns = {name: i for i, name in enumerate(result.series_header)}
    data = np.array(result.series)
    return LaserRun(result, data[:, 0], columns, data, app.dt)


def test_the_run_is_clean(laser: LaserRun) -> None:
    report = laser.report
    assert report["finite"] and report["steps"] == 10_000
    assert report["solver"] == "weighted_qp" and report["joint_limits"] is True
    assert report["limit_saturations"]["total"] == 0
    assert report["loop_closure_residual_max"] < 1e-8
    assert report["warnings"] == []
    assert report["skills_us"]["median"] > 0


def test_every_composite_state_is_visited_in_order(laser: LaserRun) -> None:
    visits = [
        (entry["time"], state)
        for entry in laser.report["fsm_trace"]
        if entry["machine"] == "itasc"
        for state in entry["entered"]
        if state in COMPOSITE_STATES
    ]
    assert [state for _, state in visits] == COMPOSITE_STATES
    times = [t for t, _ in visits]
    assert times == pytest.approx([0.0, 6.0, 16.0], abs=1e-9)
    # the manual's events are sent by the composite states
    composite_sources = {f"itasc:{state}" for state in COMPOSITE_STATES}
    sent = [(e["time"], e["name"]) for e in laser.report["events"]
            if e["source"] in composite_sources]
    assert [t for t, _ in sent] == pytest.approx([0.0, 6.0, 6.0, 16.0], abs=1e-9)
    names = [name for _, name in sent]
    assert names == ["e_traceCircleOnTable", "e_traceCircleOnTable", "e_traceSquareOnBarrel",
                     "e_holdStill"]
    # the lifecycle ran through to the end: the application FSM stopped at 20 s
    last = [e for e in laser.report["fsm_trace"] if e["machine"] == "application"][-1]
    assert last["target"] == "Stopped" and last["time"] == pytest.approx(DURATION)


def test_the_run_ends_done_in_the_intended_ends(laser: LaserRun) -> None:
    """The HoldStill states are intended ends (end: true): the report says done there, and
    they raise no e_done (a final state would, and the levels would move on)."""
    assert laser.report["skills_end"] == {
        machine: {"state": "HoldStill", "done": True}
        for machine in ("itasc", "TraceOnTable", "TraceOnBarrel")
    }
    assert not [e for e in laser.report["events"]
                if e["name"] == "e_done" and "HoldStill" in e["source"]]


def test_each_task_is_active_exactly_when_its_state_says(laser: LaserRun) -> None:
    for machine, (cc, active_states) in TASKS.items():
        (switched_on,) = laser.entered(machine, min(active_states - {"HoldStill"}))
        weight = laser(f"{cc}:wy_global")
        for t, w in zip(laser.t, weight, strict=True):
            state = laser.state_at(machine, active_states, t)
            # the ramp starts at 0 at the entry step: the task takes part from the next tick
            expected = state is not None and t > switched_on + 1e-9
            assert (w > 0.0) == expected, (machine, t, w, state)
        # ... and the report's active time agrees
        active_s = laser.report["tasks"][cc]["active_s"]
        assert active_s == pytest.approx(DURATION - switched_on - laser.dt, abs=1e-9)
    # the ramps: Wy_global rises linearly to 1 in RAMP seconds and stays there
    (on,) = laser.entered("TraceOnBarrel", "TraceSquareOnBarrel")
    weight = laser("CC_LaserOnBarrel:wy_global")
    ramp = (laser.t > on) & (laser.t < on + RAMP)
    np.testing.assert_allclose(weight[ramp], (laser.t[ramp] - on) / RAMP, atol=1e-9)
    assert np.all(weight[laser.t >= on + RAMP] == 1.0)


def _tracing(laser: LaserRun, machine: str, state: str) -> np.ndarray:
    """Ticks while ``machine`` is in ``state``, after the activation ramp."""
    (on,) = laser.entered(machine, state)
    (off,) = laser.entered(machine, "HoldStill")
    return (laser.t >= on + RAMP) & (laser.t < off)


def test_the_circle_on_the_table_is_tracked_within_1_mm(laser: LaserRun) -> None:
    mask = _tracing(laser, "TraceOnTable", "TraceCircleOnTable")
    x, y = laser("CC_LaserOnTable:y:x")[mask], laser("CC_LaserOnTable:y:y")[mask]
    xd, yd = laser("CC_LaserOnTable:yd:x")[mask], laser("CC_LaserOnTable:yd:y")[mask]
    # the desired spot runs on the circle of radius 0.1 m about the table top's centre ...
    np.testing.assert_allclose(np.hypot(xd, yd), CIRCLE_RADIUS, atol=1e-12)
    turned = np.unwrap(np.arctan2(yd, xd))
    assert turned[-1] - turned[0] > 2 * math.pi  # more than one full turn while tracing
    # ... and the laser spot follows it within 1 mm
    error = np.hypot(xd - x, yd - y)
    assert error.max() <= 1e-3, error.max()


def test_the_square_on_the_barrel_is_tracked_within_2_mm(laser: LaserRun) -> None:
    mask = _tracing(laser, "TraceOnBarrel", "TraceSquareOnBarrel")
    theta, h = laser("CC_LaserOnBarrel:y:theta")[mask], laser("CC_LaserOnBarrel:y:h")[mask]
    theta_d = laser("CC_LaserOnBarrel:yd:theta")[mask]
    h_d = laser("CC_LaserOnBarrel:yd:h")[mask]
    # the desired spot runs on the boundary of a square of side 0.08 m on the surface:
    # a rectangle of half-widths s/(2r) in theta and s/2 in h, visiting all four sides
    arc, height = RADIUS * theta_d, h_d
    half, tol = SIDE / 2, 1e-6  # the file gives theta to 8 digits
    on_side = np.isclose(np.abs(arc), half, atol=tol) | np.isclose(np.abs(height), half, atol=tol)
    assert np.all(on_side)
    assert np.all(np.abs(arc) <= half + tol) and np.all(np.abs(height) <= half + tol)
    for side in (arc > half - tol, arc < -half + tol, height > half - tol, height < -half + tol):
        assert side.any()
    # ... and the spot on the surface follows it within 2 mm (theta error times the radius)
    error = np.hypot(RADIUS * (theta_d - theta), h_d - h)
    assert error.max() <= 2e-3, error.max()


def test_the_beam_lengths_stay_in_their_range(laser: LaserRun) -> None:
    for cc in ("CC_TableDistance", "CC_BarrelDistance"):
        ranged = laser.report["ranges"][f"{cc}.d"]
        assert ranged["range"] == [0.15, 0.45]
        d = laser(f"{cc}:y:d")
        assert d.min() >= 0.15 - 1e-3 and d.max() <= 0.45 + 1e-3
        assert ranged["y_min"] >= 0.15 - 1e-3 and ranged["y_max"] <= 0.45 + 1e-3
        assert ranged["outside_max"] <= 1e-3


def test_joint_velocities_do_not_jump_when_the_tasks_switch_on(laser: LaserRun) -> None:
    names = [n for n in laser.result.series_header if n.startswith("qdot:")]
    qdot = np.vstack([np.zeros(len(names)), laser.data[:, [laser.columns[n] for n in names]]])
    jumps = np.abs(np.diff(qdot, axis=0))  # row k: the change into tick k
    bound = np.tile(PANDA_ACCELERATION, 2) * laser.dt
    for machine, state in (("TraceOnTable", "TraceCircleOnTable"),
                           ("TraceOnBarrel", "TraceSquareOnBarrel")):
        (on,) = laser.entered(machine, state)
        window = (laser.t >= on - 1e-9) & (laser.t <= on + RAMP + 0.1)
        assert np.all(jumps[window] <= bound), (machine, jumps[window].max(axis=0))
