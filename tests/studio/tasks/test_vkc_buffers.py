"""The VKC's per-tick Jacobians, written into its own arrays (no allocation per tick)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from studio.application import Application
from studio.bench_applications import pandas_project
from studio.project.build import build_application
from studio.project.schema import ProjectSpec


def two_panda_app(o1: str, o2: str) -> Application:
    data = pandas_project(2, "wdls")
    data["virtual_kinematic_chains"].append(
        {"name": "VKC_Between", "o1": o1, "o2": o2, "chain": "cartesian"}
    )
    data["constraint_controllers"].append(
        {"name": "CC_Between", "vkc": "VKC_Between", "priority": 3, "outputs": ["x"],
         "kp": 1.0, "weights": 0.01, "active": True}
    )
    return build_application(ProjectSpec.model_validate(data))


@pytest.mark.parametrize(
    ("o1", "o2"), [("tool_1", "tool_2"), ("tool_1", "top_2"), ("top_1", "tool_2")]
)
def test_h_is_jf_inverse_times_the_relative_jacobian(o1: str, o2: str) -> None:
    app = two_panda_app(o1, o2)
    vkc = app.vkcs["VKC_Between"]
    app.tick()
    arrays = (vkc.J_rel, vkc.H, vkc.feature_velocities)
    for _ in range(3):
        qdot = app.tick()
    # the same arrays, rewritten
    assert all(a is b for a, b in zip(arrays, (vkc.J_rel, vkc.H, vkc.feature_velocities),
                                      strict=True))
    frame_1, frame_2 = app.scene.frame(o1), app.scene.frame(o2)
    twist = np.zeros((6, app.scene.n_joints))
    if frame_2.on_robot:
        twist += frame_2.J_world_frame
    if frame_1.on_robot:
        twist -= frame_1.J_world_frame
    assert np.abs(twist).max() > 0.1
    J_rel = frame_2.T_world_frame.toActionMatrixInverse() @ twist
    np.testing.assert_allclose(vkc.J_rel, J_rel, rtol=0, atol=1e-12)
    np.testing.assert_allclose(vkc.H, vkc.Jf_inv @ J_rel, rtol=0, atol=1e-12)
    np.testing.assert_allclose(vkc.feature_velocities, vkc.H @ qdot, rtol=0, atol=1e-15)
    # H maps q̇ to χ̇f: the chain's twist J_f χ̇f equals the relative twist J_rel q̇
    np.testing.assert_allclose(vkc.Jf @ vkc.H, J_rel, atol=1e-9)


def test_the_residual_is_the_norm_of_the_closure_error_bit_for_bit() -> None:
    """The tick's pose-error norm (``ndarray.dot``) is ``sqrt(e @ e)`` of the error at the
    corrected feature coordinates, to the bit."""
    app = two_panda_app("tool_1", "tool_2")
    for _ in range(20):
        app.tick()
        for vkc in app.vkcs.values():
            error = vkc.closure_error(vkc.feature_coordinates, vkc.T_o1_o2)
            assert vkc.residual == math.sqrt(error @ error)
    rng = np.random.default_rng(5)
    for _ in range(1000):
        e = rng.standard_normal(6) * 10.0 ** rng.integers(-12, 2, size=6)
        assert e.dot(e) == e @ e
