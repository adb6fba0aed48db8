"""The PD law on the output: its step response against the analytic second-order one."""

from __future__ import annotations

import math

import numpy as np
import pytest

from studio.application import Application
from studio.tasks.control_laws import PDOnOutput, control_law_from_spec
from studio.tasks.trajectories import Setpoint

STEP = 0.1  # [rad]


def _joint_app(rate_hz: float, kp: float) -> Application:
    """A Panda whose CC holds joint 1 at a setpoint STEP away: WDLS realises ẏ = ẏ°d."""
    app = Application(rate_hz=rate_hz)
    app.add_robot("Robot", "panda")
    q1 = float(app.scene.robots["Robot"].home[0])
    app.add_constraint_controller(
        "CC_Joint", None, None, None, 1, outputs=["Robot.panda_joint1"], kp=kp, active=True,
        trajectory=Setpoint([q1 + STEP]),
    )
    app.add_solver("Solver")
    app.configure()
    return app


def _analytic_error(t: np.ndarray, kp: float, kd: float, tau: float) -> np.ndarray:
    """e(t) of ė = −Kp e + Kd v, τ v̇ = Kp e − (1 + Kd) v, e(0) = STEP, v(0) = 0."""
    b, c = kp + (1.0 + kd) / tau, kp / tau
    root = math.sqrt(b * b - 4.0 * c)  # ζ ≥ 1: real poles
    s1, s2 = (-b + root) / 2.0, (-b - root) / 2.0
    e0, de0 = STEP, -kp * STEP
    a = (de0 - s2 * e0) / (s1 - s2)
    return a * np.exp(s1 * t) + (e0 - a) * np.exp(s2 * t)


@pytest.mark.parametrize(("kd", "tau"), [(0.5, 0.05), (2.0, 0.02), (0.2, 0.2)])
def test_step_response_is_the_analytic_second_order_one(kd: float, tau: float) -> None:
    kp, rate = 2.0, 4000.0
    app = _joint_app(rate, kp)
    cc = app.ccs["CC_Joint"]
    cc.control_law = PDOnOutput(1, kd, filter_time=tau)
    times, errors = [], []
    for _ in range(int(3.0 * rate)):
        app.tick()
        times.append(app.time - app.dt)
        errors.append(float(cc.error[0]))
    expected = _analytic_error(np.array(times), kp, kd, tau)
    # the discretisation (explicit Euler of the robot, backward Euler of the filter) leaves
    # about 1e-4 · STEP at 4 kHz; a wrong pole (ζ, ωn) or law is off by far more
    np.testing.assert_allclose(errors, expected, atol=5e-4 * STEP)
    p_only = _analytic_error(np.array(times), kp, 0.0, tau)
    assert errors[int(rate)] > p_only[int(rate)] + 1e-3  # the derivative term slows the step


def test_no_derivative_kick_and_kd_zero_is_the_p_law() -> None:
    app = _joint_app(500.0, 3.0)
    cc = app.ccs["CC_Joint"]
    cc.control_law = PDOnOutput(1, 0.0, filter_time=0.01)
    reference = _joint_app(500.0, 3.0)
    for _ in range(200):
        app.tick()
        reference.tick()
        assert cc.ydot_desired[0] == pytest.approx(reference.ccs["CC_Joint"].ydot_desired[0],
                                                   abs=1e-15)
    kicked = _joint_app(500.0, 3.0)
    kicked.ccs["CC_Joint"].control_law = PDOnOutput(1, 5.0, filter_time=0.01)
    kicked.tick()  # the setpoint step: the derivative acts on y, which has not moved yet
    assert kicked.ccs["CC_Joint"].ydot_desired[0] == pytest.approx(3.0 * STEP)


def test_control_law_from_the_project_format() -> None:
    law = control_law_from_spec({"type": "pd", "kd": [0.5, 1.0], "filter_time": 0.02}, 2)
    assert isinstance(law, PDOnOutput) and law.kd.tolist() == [0.5, 1.0]
    with pytest.raises(ValueError, match="unknown control law"):
        control_law_from_spec({"type": "pid", "kd": 1}, 1)
    with pytest.raises(ValueError, match="unknown key"):
        control_law_from_spec({"type": "pd", "kd": 1, "ki": 2}, 1)
    with pytest.raises(ValueError, match="kd must be finite and ≥ 0"):
        control_law_from_spec({"type": "pd", "kd": -1}, 1)
    with pytest.raises(ValueError, match="filter_time"):
        control_law_from_spec({"type": "pd", "kd": 1, "filter_time": 0}, 1)
