"""The watchdog: a robot whose loop stalls is stopped within the configured number of
servo ticks, and the skills receive the fault as ``e_emergency``."""

from __future__ import annotations

import itertools
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from studio.drivers import DriverStatus, ServoThread, Watchdog
from studio.project.build import build_application
from studio.project.io import load_project
from studio.project.schema import ProjectSpec
from studio.run import run_application
from studio.skills.project import ProjectSkills, load_project_skills

REPOSITORY = Path(__file__).resolve().parents[3]
TRACE_LINE = REPOSITORY / "projects" / "trace_line"
LASER = REPOSITORY / "projects" / "laser_tracing"


def with_driver(project: Path, driver: Any) -> ProjectSpec:
    data = load_project(project).model_dump(mode="json", exclude_none=True)
    data["robots"][0]["driver"] = driver
    return ProjectSpec.model_validate(data)


def test_the_watchdog_trips_at_the_limit_of_missed_ticks_in_a_row() -> None:
    watchdog = Watchdog(3)
    assert not watchdog.servo_tick()  # fed at the start
    for _ in range(5):  # fed before every tick: never a miss
        watchdog.feed()
        assert not watchdog.servo_tick() and watchdog.missed == 0
    assert [watchdog.servo_tick(), watchdog.servo_tick()] == [False, False]
    watchdog.feed()  # a command resets the count
    assert not watchdog.servo_tick() and watchdog.missed == 0
    assert [watchdog.servo_tick() for _ in range(5)] == [False, False, True, False, False]
    assert watchdog.tripped and watchdog.missed == 5
    watchdog.reset()
    assert not watchdog.tripped and not watchdog.servo_tick()
    with pytest.raises(ValueError, match="at least 1 tick"):
        Watchdog(0)


def test_a_stalled_loop_stops_the_kinematic_robot_after_the_configured_ticks() -> None:
    app = build_application(with_driver(TRACE_LINE, {"type": "kinematic",
                                                      "watchdog_ticks": 5}), TRACE_LINE)
    assert app.robots is not None
    for _ in range(10):
        app.tick()
    driver = app.robots.drivers["Robot"]
    assert driver.status is DriverStatus.RUNNING and not app.driver_faults
    # the injected stall: the robot's servo clock runs on, the loop writes nothing
    positions = [driver.read().q.copy()]
    for _ in range(8):
        driver.advance(app.dt)
        positions.append(driver.read().q.copy())
    moved = [not np.array_equal(a, b) for a, b in itertools.pairwise(positions)]
    # ticks 1-4 without a command keep the last one (as a robot does); the 5th stops it
    assert moved == [True] * 4 + [False] * 4
    assert driver.status is DriverStatus.FAULT
    assert "watchdog: 5 servo ticks without a command (limit 5)" in driver.fault_message
    app.tick()  # the loop is back: it reads the fault, the robot stays stopped
    assert [f.robot for f in app.driver_faults] == ["Robot"]
    np.testing.assert_array_equal(app.robots.q, positions[-1])
    report = run_application(app, 0.1).report  # a run afterwards reports it
    assert report["drivers"]["Robot"]["status"] == "fault"
    assert any("driver fault" in w and "watchdog" in w for w in report["warnings"])


def test_the_skills_receive_the_fault_as_an_emergency() -> None:
    app = build_application(with_driver(LASER, {"type": "kinematic", "watchdog_ticks": 3}),
                            LASER)
    supervisor = load_project_skills(LASER, app)
    assert supervisor is not None and app.robots is not None
    session = ProjectSkills(app, supervisor)
    session.start()
    for _ in range(5):
        session.tick()
    assert supervisor.running and not supervisor.in_emergency
    for _ in range(3):  # stall: three servo ticks of LeftArm without a command
        app.robots.drivers["LeftArm"].advance(app.dt)
    session.tick()
    assert supervisor.in_emergency and not supervisor.running
    events = session.report()["events"]
    assert {"name": "e_emergency", "source": "driver:LeftArm"} in [
        {"name": e["name"], "source": e["source"]} for e in events]
    # RightArm's driver did not fault; the application stands still from now on
    assert app.robots.drivers["RightArm"].status is DriverStatus.RUNNING
    q = app.robots.q.copy()
    session.tick()
    np.testing.assert_array_equal(app.robots.q, q)


def test_a_real_stall_trips_a_hardware_drivers_watchdog_on_its_own_clock(
        fake_arm_plugin: str) -> None:
    """A plug-in whose servo runs in its own thread: the loop really stalls (sleeps)."""
    limit, period = 10, 0.02  # 0.2 s: a loaded machine does not stall a tick that long
    app = build_application(with_driver(LASER, {"type": fake_arm_plugin, "watchdog_ticks": limit,
                                                "servo_period": period}), LASER)
    supervisor = load_project_skills(LASER, app)
    assert supervisor is not None and app.robots is not None
    arm: Any = app.robots.drivers["LeftArm"]
    session = ProjectSkills(app, supervisor)
    session.start()
    try:
        for _ in range(2):
            session.tick()
        assert arm.status is DriverStatus.RUNNING
        stall_from = len(arm.log)  # the servo ticks from here on get no command
        deadline = time.monotonic() + 20.0
        while arm.status is not DriverStatus.FAULT and time.monotonic() < deadline:
            time.sleep(period)  # the stalled loop
        assert arm.status is DriverStatus.FAULT, arm.report()
        during = arm.log[stall_from:]
        # the arm moved only on servo ticks with fewer than `limit` misses in a row, and
        # stopped on the tick that counted the `limit`-th
        assert all(missed < limit for _, moved, _, missed in during if moved), during
        tripped = next(e for e in during if e[2] is DriverStatus.FAULT)
        assert tripped[3] == limit and not tripped[1]
        assert f"{limit} servo ticks without a command" in arm.fault_message
        session.tick()  # the loop is back
        assert supervisor.in_emergency
        assert any(e["source"] == "driver:LeftArm" and e["name"] == "e_emergency"
                   for e in session.report()["events"])
    finally:
        app.robots.stop()


def test_the_servo_thread_ticks_on_its_clock_until_stopped() -> None:
    times: list[float] = []
    servo = ServoThread(times.append, 0.002)
    servo.start()
    deadline = time.monotonic() + 10.0
    while len(times) < 3 and time.monotonic() < deadline:
        time.sleep(0.002)
    servo.stop()
    count = len(times)
    assert count >= 3 and times == sorted(times) and servo.ticks == count
    time.sleep(0.01)
    assert len(times) == count  # stopped
    with pytest.raises(ValueError, match="servo period"):
        ServoThread(times.append, 0.0)
