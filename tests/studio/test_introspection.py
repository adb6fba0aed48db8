"""Teaching-mode introspection of a tick, checked against independent computations."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from studio.application import Application
from studio.introspection import IntrospectionError, inspect_tick
from studio.project.io import build_application, load_project
from studio.skills.project import ProjectSkills, load_project_skills
from studio.solvers.levels import PriorityLevel
from studio.solvers.wdls import WDLSPrioritySolver

PROJECTS = Path(__file__).resolve().parents[2] / "projects"


def trace_line(ticks: int = 3) -> Application:
    """trace_line after ``ticks`` ticks (one level, WDLS)."""
    directory = PROJECTS / "trace_line"
    app = build_application(load_project(directory), directory)
    for _ in range(ticks):
        app.tick()
    return app


def laser_tracing(solver: str, ticks: int) -> tuple[Application, ProjectSkills]:
    """laser_tracing run by its skills for ``ticks`` ticks (three levels) with ``solver``."""
    directory = PROJECTS / "laser_tracing"
    spec = load_project(directory)
    app = build_application(spec, directory, solver=solver)
    supervisor = load_project_skills(directory, app, folder=getattr(spec, "skills", None))
    assert supervisor is not None
    skills = ProjectSkills(app, supervisor)
    skills.start()
    for _ in range(ticks):
        skills.tick()
    return app, skills


def outputs_at(app: Application, cc_name: str, q: np.ndarray) -> np.ndarray:
    """``y`` of a CC at joint positions ``q``: the scene at q and the loop closed tightly
    (Newton from the current χf, to 1e-14), independently of the tick's H and A."""
    cc = app.ccs[cc_name]
    app.scene.update(q)
    vkc = cc.vkc
    if vkc is not None:
        vkc.feature_velocities = np.zeros(vkc.n_features)
        tolerance, iterations = vkc.tolerance, vkc.max_iterations
        vkc.tolerance, vkc.max_iterations = 1e-14, 50
        vkc.update(0.0)
        vkc.tolerance, vkc.max_iterations = tolerance, iterations
    return cc.measure(q)


def finite_difference_rows(app: Application, cc_name: str, q: np.ndarray) -> np.ndarray:
    """Central differences ``∂y/∂q`` (m × n) with a step of 1e-6."""
    step = 1e-6
    columns = []
    for j in range(q.shape[0]):
        dq = np.zeros_like(q)
        dq[j] = step
        columns.append((outputs_at(app, cc_name, q + dq) - outputs_at(app, cc_name, q - dq))
                       / (2 * step))
    return np.array(columns).T


def test_vkc_cc_and_rows_of_a_match_independent_computations() -> None:
    app = trace_line(3)
    q_tick = app.last_tick_q.copy()
    report = inspect_tick(app, "CC_TraceLine")
    task = report.task
    vkc = app.vkcs["VKC_TraceLine"]
    cc = app.ccs["CC_TraceLine"]
    assert report.tick == 2 and report.time == pytest.approx(2 * app.dt)
    assert report.solver == "wdls"
    assert task.vkc == "VKC_TraceLine" and task.level == 0 and task.level_rows == (0, 6)
    assert task.feature_names == ["x", "y", "z", "rx", "ry", "rz"]
    assert task.feature_units == ["m", "m", "m", "rad", "rad", "rad"]
    assert report.joint_units == ["rad"] * 7
    assert report.joints[0] == "Robot.panda_joint1"
    np.testing.assert_array_equal(report.q, q_tick)
    # χf closes the loop: the chain's pose at χf is the frames' relative pose
    T_o1_o2 = vkc.o1.T_world_frame.actInv(vkc.o2.T_world_frame)
    gap = pin.log6(vkc.pose(task.chi_f).actInv(T_o1_o2)).vector
    assert np.linalg.norm(gap) < 1e-9
    assert task.closure is not None and task.closure.residual < 1e-9
    assert report.closures["VKC_TraceLine"] == task.closure
    # Jf against finite differences of the chain's pose: T(χ + δ) ≈ T(χ) exp(Jf δ)
    step = 1e-7
    for column in range(6):
        delta = np.zeros(6)
        delta[column] = step
        twist = pin.log6(vkc.pose(task.chi_f).actInv(vkc.pose(task.chi_f + delta))).vector
        np.testing.assert_allclose(task.Jf[:, column], twist / step, atol=1e-6)
    # the control law, recomputed: y = χf (all six outputs), ẏ°d = ẏd + Kp (yd − y)
    np.testing.assert_allclose(task.y, task.chi_f, atol=1e-15)
    yd, yd_dot = cc.trajectory.sample(report.time - cc.trajectory_start_time)  # type: ignore[union-attr]
    np.testing.assert_allclose(task.yd, yd)
    np.testing.assert_allclose(task.yd_dot, yd_dot)
    np.testing.assert_allclose(task.ydot_desired, yd_dot + 10.0 * (yd - task.y), atol=1e-12)
    np.testing.assert_allclose(task.wy, np.ones(6))
    # the rows of A are ∂y/∂q: central differences of the outputs along each joint
    rows = finite_difference_rows(app, "CC_TraceLine", q_tick)
    np.testing.assert_allclose(task.A, rows, atol=2e-6)
    # one level only: its contribution is the whole q̇ the tick used
    assert len(report.levels) == 1
    np.testing.assert_allclose(report.levels[0].delta_qdot, report.qdot, atol=1e-12)
    np.testing.assert_allclose(report.levels[0].achieved, task.A @ report.qdot)


def test_wdls_contributions_sum_to_the_ticks_qdot_and_respect_the_priorities() -> None:
    app, _skills = laser_tracing("wdls", 600)  # 1.2 s: the circle on the table runs
    assert app.ccs["CC_LaserOnTable"].active
    q_tick = app.last_tick_q.copy()
    report = inspect_tick(app, "CC_LaserOnTable")
    assert [level.priority for level in report.levels] == [1, 2, 3]
    assert report.task.level == 1 and report.task.level_rows == (0, 2)
    assert report.levels[1].rows[:2] == ["CC_LaserOnTable.x", "CC_LaserOnTable.y"]
    total = sum(level.delta_qdot for level in report.levels)
    np.testing.assert_allclose(total, report.qdot, rtol=0, atol=1e-9)
    assert report.sum_error < 1e-9
    assert np.linalg.norm(report.levels[1].delta_qdot) > 1e-3  # the circle moves the arm
    # independently: a fresh WDLS solver on copies of the levels 1..k
    levels = [
        PriorityLevel(level.A.copy(), level.ydot.copy(), level.wy.copy(),
                      np.array(level.inequality), level.ydot_min.copy(),
                      level.ydot_max.copy()) if level.inequality is not None
        else PriorityLevel(level.A.copy(), level.ydot.copy(), level.wy.copy())
        for level in app.levels
    ]
    one = WDLSPrioritySolver().solve(levels[:1], wq=app.joint_weights)
    two = WDLSPrioritySolver().solve(levels[:2], wq=app.joint_weights)
    np.testing.assert_allclose(report.levels[0].delta_qdot, one, atol=1e-12)
    np.testing.assert_allclose(report.levels[1].delta_qdot, two - one, atol=1e-12)
    # the null space made visible: level 3's step does not move level 2's outputs, and the
    # contributions are orthogonal in the joint weights' metric
    A2, wy2 = app.levels[1].A, app.levels[1].wy
    assert np.linalg.norm(np.sqrt(wy2) * (A2 @ report.levels[2].delta_qdot)) < 1e-9
    assert report.effect[2, 1] < 1e-9
    assert report.effect[1, 1] > 1e-3
    assert abs(report.wq_inner[1, 2]) < 1e-9 and abs(report.wq_inner[2, 1]) < 1e-9
    # the rows of the selected task are ∂y/∂q (both arms' joints; only the left arm moves it)
    rows = finite_difference_rows(app, "CC_LaserOnTable", q_tick)
    np.testing.assert_allclose(report.task.A, rows, atol=2e-6)
    assert np.abs(report.task.A[:, 7:]).max() == 0.0
    # level 1 holds the beam-length ranges: inequality rows with their bounds
    assert report.levels[0].inequality == [True, True]
    assert np.all(report.levels[0].ydot_min < 0) and np.all(report.levels[0].ydot_max > 0)


def test_qp_contributions_use_the_same_solver_type_and_the_ticks_bounds() -> None:
    app, _skills = laser_tracing("cascade_qp", 600)
    report = inspect_tick(app, "CC_LaserOnTable")
    assert report.solver == "cascade_qp"
    assert report.bounds is not None
    lower, upper = report.bounds
    assert np.all(lower <= upper) and np.all(np.isfinite(lower))
    total = sum(level.delta_qdot for level in report.levels)
    np.testing.assert_allclose(total, report.qdot_sum, atol=1e-12)
    # a fresh cascade QP on the same levels and bounds finds the tick's q̇ (its tolerance)
    assert report.sum_error < 1e-6
    np.testing.assert_allclose(report.qdot_sum, report.qdot, atol=1e-6)
    # strict priorities: level 2's contribution keeps level 3 out of its way and vice versa
    assert report.effect[2, 1] < 1e-5


def test_the_report_is_a_copy_and_bad_requests_are_refused() -> None:
    directory = PROJECTS / "trace_line"
    app = build_application(load_project(directory), directory)
    with pytest.raises(IntrospectionError, match="no control tick"):
        inspect_tick(app, "CC_TraceLine")
    app.tick()
    with pytest.raises(IntrospectionError, match=r"unknown task 'CC_Nope'.*CC_TraceLine"):
        inspect_tick(app, "CC_Nope")
    report = inspect_tick(app, "CC_TraceLine")
    chi, A = report.task.chi_f.copy(), report.task.A.copy()
    app.tick()
    np.testing.assert_array_equal(report.task.chi_f, chi)
    np.testing.assert_array_equal(report.task.A, A)
    assert inspect_tick(app, "CC_TraceLine").tick == 1
