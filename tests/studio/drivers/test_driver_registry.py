"""Choosing a robot's driver: names, options, clear errors, plug-ins by entry point."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

from studio.drivers import DriverChoice, RobotDrivers, driver_class, driver_names
from studio.drivers.kinematic import KinematicDriver
from studio.project.build import build_application
from studio.project.io import load_project
from studio.project.schema import ProjectSpec, RobotSpec
from studio.run import run_application

REPOSITORY = Path(__file__).resolve().parents[3]
TRACE_LINE = REPOSITORY / "projects" / "trace_line"


def with_driver(driver: object, project: Path = TRACE_LINE) -> ProjectSpec:
    """The project's spec with its first robot on ``driver``."""
    data = load_project(project).model_dump(mode="json", exclude_none=True)
    data["robots"][0]["driver"] = driver
    return ProjectSpec.model_validate(data)


def test_no_driver_is_the_kinematic_one() -> None:
    assert DriverChoice.parse(None) == DriverChoice("kinematic", {})
    assert driver_class("kinematic") is KinematicDriver
    assert driver_names()[:2] == ["kinematic", "mujoco"]


@pytest.mark.parametrize(("value", "message"), [
    ("mujocoo", "unknown driver 'mujocoo' (drivers: kinematic, mujoco"),
    ({"type": "mujoco", "comand_delay": 0.004}, "comand_delay: Extra inputs are not permitted"),
    ({"type": "mujoco", "command_delay": -1}, "command_delay: Input should be greater than"),
    ({"command_delay": 0.004}, "a driver mapping needs a 'type'"),
    ({"type": "kinematic", "watchdog_ticks": 0}, "watchdog_ticks: Input should be greater"),
])
def test_unknown_drivers_and_options_are_refused_by_name(value: object, message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("(", r"\(")):
        DriverChoice.parse(value)  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match=message.replace("(", r"\(")):
        RobotSpec.model_validate({"name": "Robot", "model": "panda", "driver": value})


def test_the_options_error_lists_the_drivers_options() -> None:
    with pytest.raises(ValueError, match=r"options: watchdog_ticks, timestep, bandwidth_hz"):
        DriverChoice.parse({"type": "mujoco", "bandwidth": 3})


def test_an_explicit_kinematic_driver_gives_the_default_run() -> None:
    default = run_application(build_application(load_project(TRACE_LINE), TRACE_LINE), 0.5)
    explicit = run_application(
        build_application(with_driver({"type": "kinematic"}), TRACE_LINE), 0.5)
    for report in (default.report, explicit.report):
        assert report["drivers"] == {"Robot": {"type": "kinematic", "status": "running",
                                               "fault": None, "fault_time": None}}
    assert default.report["tasks"] == explicit.report["tasks"]


def test_a_plugin_registered_by_entry_point_drives_a_robot(fake_arm_plugin: str) -> None:
    assert fake_arm_plugin in driver_names()
    spec = with_driver({"type": fake_arm_plugin, "servo_period": 0.005, "watchdog_ticks": 1000})
    app = build_application(spec, TRACE_LINE)
    assert isinstance(app.robots, RobotDrivers)
    driver = app.robots.drivers["Robot"]
    assert type(driver).__name__ == "FakeArmDriver" and driver.type_name == "fake_arm"
    try:
        q0 = app.robots.q.copy()
        # The arm's servo thread moves it on its own wall clock, by one servo period of the
        # last command at a time. Ticked until the arm has *measurably* moved (what is
        # asserted below), not until its first moving servo tick: on a loaded machine that
        # tick can follow the engine's first tick, whose command (the trajectory's start)
        # moves the arm by ~1e-6 rad, within np.allclose of q0.
        deadline = time.monotonic() + 60.0  # generous: only a broken driver waits it out
        while np.allclose(driver.read().q, q0) and time.monotonic() < deadline:
            app.tick()
            time.sleep(0.002)
    finally:
        app.robots.stop()  # the arm holds, its servo thread ends
    assert any(entry[1] for entry in driver.log)  # type: ignore[attr-defined]  # servo moved
    assert driver.options.servo_period == 0.005  # type: ignore[attr-defined]
    app.robots.read()
    np.testing.assert_array_equal(app.robots.q, driver.read().q)  # the engine's q is read()
    assert not np.allclose(app.robots.q, q0), driver.report()  # moved under the commands
    assert driver.status.value == "stopped"


def test_a_plugin_with_a_builtin_name_or_a_wrong_class_is_refused(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    site = tmp_path / "site"
    info = site / "bad_lab-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: bad-lab\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(
        "[itasc_studio.drivers]\nkinematic = bad_lab:Thing\nnot_a_driver = bad_lab:Thing\n"
        "broken = bad_lab_missing:Thing\n")
    (site / "bad_lab.py").write_text("class Thing:\n    pass\n")
    monkeypatch.syspath_prepend(str(site))
    assert driver_class("kinematic") is KinematicDriver  # the built-in wins
    with pytest.raises(ValueError, match=r"is not a subclass of studio\.drivers\.RobotDriver"):
        driver_class("not_a_driver")
    with pytest.raises(ValueError, match=r"driver plug-in 'broken' .* failed to load"):
        driver_class("broken")


def test_a_drivers_change_waits_for_a_reset_of_a_running_application() -> None:
    from studio.project.errors import ProjectError
    from studio.project.live import plan_edit

    before = load_project(TRACE_LINE)
    with pytest.raises(ProjectError, match="the driver of Robot changes with a reset"):
        plan_edit(before, with_driver({"type": "kinematic", "watchdog_ticks": 3}), TRACE_LINE)
    plan_edit(before, with_driver(None), TRACE_LINE)  # no driver is no driver: no change
