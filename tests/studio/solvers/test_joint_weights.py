"""Joint weights Wq: a heavier joint moves less with the same task; a locked joint not at all."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from studio.application import ConfigurationError
from studio.project.io import build_application, load_project
from studio.project.schema import ProjectSpec
from studio.solvers.joint_weights import JointWeights
from studio.solvers.levels import PriorityLevel
from studio.solvers.wdls import WDLSPrioritySolver

TRACE_LINE = Path(__file__).parents[3] / "projects" / "trace_line"
JOINT = "panda_joint1"


def _spec(solver: str = "wdls", **robot: object) -> ProjectSpec:
    spec = load_project(TRACE_LINE)
    robots = [spec.robots[0].model_copy(update=robot)]
    solver_spec = spec.solver.model_copy(update={"type": solver})
    return spec.model_copy(update={"robots": robots, "solver": solver_spec})


def _path_lengths(spec: ProjectSpec, ticks: int = 1000) -> tuple[np.ndarray, float]:
    """Per joint the path length Σ|Δq| over ``ticks``, and the largest task error."""
    app = build_application(spec, TRACE_LINE)
    assert app.robots is not None
    travelled = np.zeros(app.scene.n_joints)
    worst = 0.0
    for _ in range(ticks):
        before = app.robots.q.copy()
        app.tick()
        travelled += np.abs(app.robots.q - before)
        worst = max(worst, float(np.linalg.norm(app.ccs["CC_TraceLine"].error)))
    return travelled, worst


@pytest.mark.parametrize("solver", ["wdls", "weighted_qp"])
def test_a_heavier_joint_moves_less_with_the_same_task(solver: str) -> None:
    plain, plain_error = _path_lengths(_spec(solver))
    heavy, heavy_error = _path_lengths(_spec(solver, joint_weights={JOINT: 50.0}))
    assert plain[0] > 1e-3  # the line needs joint 1 when all weights are equal
    assert heavy[0] < 0.5 * plain[0]
    # the task is served as well: the redundancy moved to the other joints
    assert heavy_error < max(2 * plain_error, 1e-3)
    assert np.sum(heavy[1:]) > np.sum(plain[1:]) - 1e-9


@pytest.mark.parametrize("solver", ["wdls", "weighted_qp", "cascade_qp"])
def test_a_locked_joint_does_not_move(solver: str) -> None:
    spec = _spec(solver, locked_joints=[JOINT])
    travelled, worst = _path_lengths(spec, ticks=500)
    tolerance = 0.0 if solver == "wdls" else 1e-5  # WDLS: exact; QP: to the solver's accuracy
    assert travelled[0] <= tolerance
    assert np.sum(travelled[1:]) > 1e-2
    assert worst < 0.05


def test_wdls_infinite_weight_is_the_limit_of_large_weights() -> None:
    rng = np.random.default_rng(3)
    A = rng.normal(size=(3, 5))
    level = PriorityLevel(A, rng.normal(size=3), np.ones(3))
    solver = WDLSPrioritySolver(damping=0.0)
    locked = solver.solve([level], wq=np.array([1.0, math.inf, 1.0, 1.0, 1.0]))
    heavy = solver.solve([level], wq=np.array([1.0, 1e12, 1.0, 1.0, 1.0]))
    assert locked[1] == 0.0
    np.testing.assert_allclose(locked, heavy, atol=1e-5)
    # the locked solution is the minimum-norm one of the other joints
    free = np.delete(A, 1, axis=1)
    expected = np.linalg.pinv(free) @ level.ydot
    np.testing.assert_allclose(np.delete(locked, 1), expected, atol=1e-10)


def test_live_change_applies_on_the_next_tick() -> None:
    app = build_application(_spec(), TRACE_LINE)
    app.tick()
    app.set_joint_weights("Robot", {JOINT: 4.0}, locked=["panda_joint7"])
    assert app.joint_weights[0] == 4.0 and math.isinf(app.joint_weights[6])
    assert app.joint_weight_settings.robot_locked("Robot") == ["panda_joint7"]
    assert app.robots is not None
    q7 = float(app.robots.q[6])
    app.tick()
    assert float(app.robots.q[6]) == q7


def test_invalid_joint_weights_are_refused() -> None:
    app = build_application(_spec(), TRACE_LINE)
    with pytest.raises(ConfigurationError, match="finite and > 0"):
        app.set_joint_weights("Robot", {JOINT: 0.0})
    with pytest.raises(ConfigurationError, match="unknown joint"):
        app.set_joint_weights("Robot", {"elbow": 2.0})
    with pytest.raises(ConfigurationError, match="unknown robot"):
        app.set_joint_weights("Table", 2.0)
    with pytest.raises(ConfigurationError, match="1 or 7 values"):
        app.set_joint_weights("Robot", [1.0, 2.0])
    assert np.all(app.joint_weights == 1.0)  # nothing changed
    with pytest.raises(ValueError, match="finite and > 0"):
        ProjectSpec.model_validate(
            {"name": "p", "robots": [{"name": "R", "model": "panda", "joint_weights": -1.0}]}
        )


def test_joint_weights_per_robot_stack_in_scene_order() -> None:
    weights = JointWeights({"A": ["j1", "j2"], "B": ["k1"]})
    weights.set_robot("B", 3.0, locked=["k1"])
    weights.set_robot("A", [2.0, 5.0])
    assert weights.values.tolist() == [2.0, 5.0, 3.0]
    assert weights.for_solver(True).tolist() == [2.0, 5.0, 1.0]
    assert weights.for_solver(False).tolist() == [2.0, 5.0, math.inf]
    lower, upper = np.full(3, -1.0), np.full(3, 1.0)
    weights.lock_bounds(lower, upper)
    assert lower.tolist() == [-1.0, -1.0, 0.0] and upper.tolist() == [1.0, 1.0, 0.0]
