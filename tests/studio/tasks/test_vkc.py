"""Tests for :mod:`studio.tasks.vkc`: chain model, Jacobians, prediction and loop closure.

The VKCs are built standalone between two :class:`ObjectFrame` objects whose world poses
(and, where a test needs robot joints, world Jacobians) are set by hand.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from studio.scene.frames import ObjectFrame
from studio.tasks.library import CHAINS, cartesian, spherical
from studio.tasks.vkc import (
    AXES,
    ChainDefinition,
    LoopClosureError,
    VirtualJoint,
    VirtualKinematicChain,
)

FloatArray = np.ndarray
H = 1e-6
DT = 0.002
USER = "user7"
ALL_CHAINS = [*CHAINS, USER]


# -------------------------------------------------------------------------- helpers
def random_pose(rng: np.random.Generator, scale: float = 1.0) -> pin.SE3:
    twist = np.concatenate([rng.uniform(-scale, scale, 3), rng.uniform(-2.0, 2.0, 3)])
    return pin.exp6(pin.Motion(twist))


def user_chain() -> ChainDefinition:
    """7 joints with offsets, negative axes and a tip offset (redundant chain)."""
    rng = np.random.default_rng(1234)
    return ChainDefinition(
        USER,
        (
            VirtualJoint("a", "translation", "-x", T_before=random_pose(rng, 0.2)),
            VirtualJoint("b", "rotation", "-y", T_before=random_pose(rng, 0.2)),
            VirtualJoint("c", "translation", "-z"),
            VirtualJoint("d", "rotation", "x", T_before=random_pose(rng, 0.2)),
            VirtualJoint("e", "rotation", "-z"),
            VirtualJoint("f", "translation", "y", T_before=random_pose(rng, 0.2)),
            VirtualJoint("g", "rotation", "-x"),
        ),
        T_tip=random_pose(rng, 0.2),
        description="a test chain",
    )


def make_definition(name: str) -> ChainDefinition:
    return user_chain() if name == USER else CHAINS[name]()


def sample_chi(name: str, rng: np.random.Generator) -> FloatArray:
    """Feature coordinates well away from the chain's singularities."""
    u = rng.uniform
    rot = [u(-3.0, 3.0), u(-1.2, 1.2), u(-3.0, 3.0)]
    if name == "cartesian":
        return np.array([*u(-0.5, 0.5, 3), *rot])
    if name == "cylindrical":
        return np.array([u(-3.0, 3.0), u(0.1, 0.8), u(-0.5, 0.5), *rot])
    if name == "spherical":
        return np.array([u(-3.0, 3.0), u(0.3, math.pi - 0.3), u(0.1, 0.8), *rot])
    if name == "distance":
        return np.array([u(-3.0, 3.0), u(-1.2, 1.2), u(0.1, 0.8), *rot])
    if name == "laser_on_plane":
        return np.array([*u(-0.5, 0.5, 2), u(-1.0, 1.0), u(-1.0, 1.0), u(-3.0, 3.0), u(0.1, 0.8)])
    if name == "laser_on_cylinder":
        return np.array(
            [u(-3.0, 3.0), u(-0.5, 0.5), u(-1.0, 1.0), u(-1.0, 1.0), u(-3.0, 3.0), u(0.1, 0.8)]
        )
    if name == USER:
        return u(-1.0, 1.0, 7)
    raise AssertionError(name)


def frames(n_joints: int = 0) -> tuple[ObjectFrame, ObjectFrame]:
    o1 = ObjectFrame("o1", "A", "base", pin.SE3.Identity())
    o2 = ObjectFrame("o2", "B", "base", pin.SE3.Identity())
    o1.J_world_frame = np.zeros((6, n_joints))
    o2.J_world_frame = np.zeros((6, n_joints))
    if n_joints:
        # frames carried by (pretend) robot joints, as Scene.add_object_frame marks them
        o1.pin_frame_id = o2.pin_frame_id = 0
    return o1, o2


def placed_vkc(
    name: str, rng: np.random.Generator, n_joints: int = 0, **kwargs: object
) -> tuple[VirtualKinematicChain, FloatArray]:
    """A VKC whose frames are at a random relative pose reachable at ``chi`` (returned)."""
    o1, o2 = frames(n_joints)
    vkc = VirtualKinematicChain("VKC", o1, o2, make_definition(name), n_joints, **kwargs)  # type: ignore[arg-type]
    chi = sample_chi(name, rng)
    o1.T_world_frame = random_pose(rng)
    o2.T_world_frame = o1.T_world_frame * vkc.pose(chi)
    return vkc, chi


def pose_error(A: pin.SE3, B: pin.SE3) -> float:
    return float(np.linalg.norm(pin.log6(A.actInv(B)).vector))


def finite_difference_jacobian(vkc: VirtualKinematicChain, chi: FloatArray) -> FloatArray:
    T = vkc.pose(chi)
    J = np.zeros((6, chi.shape[0]))
    for k in range(chi.shape[0]):
        step = np.zeros_like(chi)
        step[k] = H
        plus = pin.log6(T.actInv(vkc.pose(chi + step))).vector
        minus = pin.log6(T.actInv(vkc.pose(chi - step))).vector
        J[:, k] = (plus - minus) / (2.0 * H)
    return J


def refine(vkc: VirtualKinematicChain, chi: FloatArray, T_target: pin.SE3) -> FloatArray:
    """Newton steps to machine precision (test-side, for finite differences of χ)."""
    chi = chi.copy()
    for _ in range(6):
        chi = chi + np.linalg.pinv(vkc.jacobian(chi)) @ vkc.closure_error(chi, T_target)
    return chi


def joint_motion(joint: VirtualJoint, value: float) -> pin.SE3:
    axis = np.array(AXES[joint.axis])
    if joint.kind == "translation":
        return pin.SE3(np.eye(3), value * axis)
    return pin.SE3(pin.exp3(value * axis), np.zeros(3))


# ------------------------------------------------------------------ the chain model
def test_user_chain_pose_is_the_product_of_its_joints() -> None:
    chain = user_chain()
    vkc = VirtualKinematicChain("VKC", *frames(), chain, 0)
    rng = np.random.default_rng(0)
    for _ in range(5):
        chi = rng.uniform(-1.0, 1.0, 7)
        expected = pin.SE3.Identity()
        for joint, value in zip(chain.joints, chi, strict=True):
            expected = expected * joint.T_before * joint_motion(joint, float(value))
        expected = expected * chain.T_tip
        np.testing.assert_allclose(vkc.pose(chi).homogeneous, expected.homogeneous, atol=1e-14)


def test_negative_axes_move_the_opposite_way() -> None:
    joints = tuple(
        VirtualJoint(f"j{i}", kind, axis)  # type: ignore[arg-type]
        for i, (kind, axis) in enumerate(
            [
                ("translation", "-x"),
                ("translation", "-y"),
                ("translation", "-z"),
                ("rotation", "-x"),
                ("rotation", "-y"),
                ("rotation", "-z"),
            ]
        )
    )
    vkc = VirtualKinematicChain("VKC", *frames(), ChainDefinition("neg", joints), 0)
    T = vkc.pose(np.array([0.1, 0.2, 0.3, 0.0, 0.0, 0.0]))
    np.testing.assert_allclose(T.translation, [-0.1, -0.2, -0.3], atol=1e-15)
    T = vkc.pose(np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.5]))
    np.testing.assert_allclose(T.rotation, pin.utils.rotate("z", -0.5), atol=1e-15)
    T = vkc.pose(np.array([0.0, 0.0, 0.0, 0.4, 0.0, 0.0]))
    np.testing.assert_allclose(T.rotation, pin.utils.rotate("x", -0.4), atol=1e-15)


def test_user_chain_jacobian_matches_finite_differences() -> None:
    vkc = VirtualKinematicChain("VKC", *frames(), user_chain(), 0)
    rng = np.random.default_rng(1)
    for _ in range(5):
        chi = rng.uniform(-1.5, 1.5, 7)
        J = vkc.jacobian(chi)
        assert J.shape == (6, 7)
        np.testing.assert_allclose(J, finite_difference_jacobian(vkc, chi), atol=1e-6, rtol=0)


def test_closure_error_is_the_body_twist_to_the_target() -> None:
    rng = np.random.default_rng(2)
    vkc = VirtualKinematicChain("VKC", *frames(), cartesian(), 0)
    chi = sample_chi("cartesian", rng)
    delta = rng.normal(size=6) * 1e-2
    target = vkc.pose(chi) * pin.exp6(pin.Motion(delta))
    np.testing.assert_allclose(vkc.closure_error(chi, target), delta, atol=1e-14)


# ---------------------------------------------------------------------- loop closure
@pytest.mark.parametrize("name", ALL_CHAINS)
def test_initialize_closes_the_loop(name: str) -> None:
    rng = np.random.default_rng(10 + ALL_CHAINS.index(name))
    for _ in range(3):
        vkc, _chi = placed_vkc(name, rng)
        vkc.initialize()
        assert vkc.initialized
        assert vkc.residual < 1e-10
        T_o1_o2 = vkc.o1.T_world_frame.actInv(vkc.o2.T_world_frame)
        assert pose_error(vkc.pose(vkc.feature_coordinates), T_o1_o2) < 1e-10
        assert vkc.T_o1_o2.isApprox(T_o1_o2, 1e-12)


@pytest.mark.parametrize("name", ALL_CHAINS)
def test_update_converges_from_a_perturbed_warm_start(name: str) -> None:
    rng = np.random.default_rng(20 + ALL_CHAINS.index(name))
    for _ in range(3):
        vkc, _chi = placed_vkc(name, rng)
        vkc.initialize()
        for _tick in range(3):
            # the frames move a little, the warm start is off by 1e-3 … 1e-2
            vkc.o1.T_world_frame = vkc.o1.T_world_frame * pin.exp6(
                pin.Motion(rng.normal(size=6) * 1e-3)
            )
            vkc.o2.T_world_frame = vkc.o2.T_world_frame * pin.exp6(
                pin.Motion(rng.normal(size=6) * 1e-3)
            )
            n = vkc.n_features
            noise = rng.choice([-1.0, 1.0], n) * rng.uniform(1e-3, 1e-2, n)
            vkc.feature_coordinates = vkc.feature_coordinates + noise
            vkc.update(DT)
            assert np.all(np.isfinite(vkc.feature_coordinates))
            assert vkc.residual < 1e-10, (name, vkc.iterations)
            T_o1_o2 = vkc.o1.T_world_frame.actInv(vkc.o2.T_world_frame)
            T_chain = vkc.pose(vkc.feature_coordinates)
            np.testing.assert_allclose(T_chain.homogeneous, T_o1_o2.homogeneous, atol=1e-9)


@pytest.mark.parametrize("name", ALL_CHAINS)
def test_good_prediction_needs_few_iterations(name: str) -> None:
    """Frames moving with a constant twist: the prediction χ + dt·H q̇ is within O(dt²)."""
    rng = np.random.default_rng(30 + ALL_CHAINS.index(name))
    n = 6
    vkc, _chi = placed_vkc(name, rng, n_joints=n)
    G1, G2 = rng.normal(size=(6, n)) * 0.3, rng.normal(size=(6, n)) * 0.3
    vkc.o1.J_world_frame[:] = G1
    vkc.o2.J_world_frame[:] = G2
    vkc.initialize()
    qdot = rng.normal(size=n)
    for _tick in range(20):
        vkc.set_joint_velocities(qdot)
        previous = vkc.feature_coordinates.copy()
        predicted = previous + DT * vkc.feature_velocities
        # spatial (world) twists: T(t + dt) = exp(V dt) · T(t)
        vkc.o1.T_world_frame = pin.exp6(pin.Motion(G1 @ qdot * DT)) * vkc.o1.T_world_frame
        vkc.o2.T_world_frame = pin.exp6(pin.Motion(G2 @ qdot * DT)) * vkc.o2.T_world_frame
        vkc.update(DT)
        assert vkc.residual < 1e-10
        assert vkc.iterations <= 3
        # the prediction is good to second order: it covers nearly all of the step
        step = np.linalg.norm(vkc.feature_coordinates - previous)
        assert step > 0.0
        assert np.linalg.norm(vkc.feature_coordinates - predicted) < 0.05 * step


@pytest.mark.parametrize("name", ALL_CHAINS)
def test_H_matches_finite_differences_of_the_closed_loop(name: str) -> None:
    """χ̇f = H q̇ with H = Jf⁻¹ Ad(T_o2_world)(J_o2 − J_o1), checked against the loop."""
    rng = np.random.default_rng(40 + ALL_CHAINS.index(name))
    n = 5
    vkc, _chi = placed_vkc(name, rng, n_joints=n)
    G1, G2 = rng.normal(size=(6, n)), rng.normal(size=(6, n))
    vkc.o1.J_world_frame[:] = G1
    vkc.o2.J_world_frame[:] = G2
    vkc.initialize()
    T1, T2 = vkc.o1.T_world_frame.copy(), vkc.o2.T_world_frame.copy()
    chi0 = refine(vkc, vkc.feature_coordinates, T1.actInv(T2))
    qdot = rng.normal(size=n)
    moved = []
    for sign in (1.0, -1.0):
        T1s = pin.exp6(pin.Motion(sign * H * (G1 @ qdot))) * T1
        T2s = pin.exp6(pin.Motion(sign * H * (G2 @ qdot))) * T2
        moved.append(refine(vkc, chi0, T1s.actInv(T2s)))
    fd = (moved[0] - moved[1]) / (2.0 * H)
    assert vkc.H.shape == (vkc.n_features, n)
    np.testing.assert_allclose(vkc.H @ qdot, fd, atol=1e-6, rtol=0)
    # J_rel is the body twist of o2 relative to o1, in o2
    np.testing.assert_allclose(vkc.J_rel, T2.inverse().toActionMatrix() @ (G2 - G1), atol=1e-12)
    np.testing.assert_allclose(vkc.Jf, vkc.jacobian(vkc.feature_coordinates), atol=1e-15)
    np.testing.assert_allclose(vkc.Jf @ vkc.Jf_inv, np.eye(6), atol=1e-9)


def test_update_before_initialize_closes_the_loop() -> None:
    vkc, _chi = placed_vkc("spherical", np.random.default_rng(50))
    assert not vkc.initialized
    vkc.update(DT)
    assert vkc.initialized
    assert vkc.residual < 1e-10


def test_given_initial_values_select_the_branch() -> None:
    """With ``initial`` the loop is closed from those values, not from the closed form."""
    o1, o2 = frames()
    chi = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    # the same rotation on the other branch of Rx·Ry·Rz: (a + π, π − b, c + π)
    other = np.array([0.1, 0.2, 0.3, 0.4 + math.pi, math.pi - 0.5, 0.6 + math.pi])
    plain = VirtualKinematicChain("VKC", o1, o2, cartesian(), 0)
    o2.T_world_frame = plain.pose(chi)
    assert pose_error(plain.pose(other), plain.pose(chi)) < 1e-12
    plain.initialize()
    np.testing.assert_allclose(plain.feature_coordinates, chi, atol=1e-10)
    seeded = VirtualKinematicChain("VKC", o1, o2, cartesian(), 0, initial=other + 0.01)
    seeded.initialize()
    np.testing.assert_allclose(seeded.feature_coordinates, other, atol=1e-9)


def test_unreachable_pose_raises_loop_closure_error() -> None:
    joints = tuple(
        VirtualJoint(name, "translation", axis)
        for name, axis in zip("abcdef", ["x", "y", "z", "-x", "-y", "-z"], strict=True)
    )
    o1, o2 = frames()
    o2.T_world_frame = pin.SE3(pin.utils.rotate("z", 1.0), np.zeros(3))
    vkc = VirtualKinematicChain("VKC_T", o1, o2, ChainDefinition("translations", joints), 0)
    with pytest.raises(LoopClosureError, match=r"VKC 'VKC_T'.*does not close"):
        vkc.initialize()


# ----------------------------------------------------------------------- singularities
def _run_through(vkc: VirtualKinematicChain, rng: np.random.Generator) -> None:
    for _ in range(5):
        vkc.set_joint_velocities(rng.normal(size=vkc.H.shape[1]))
        vkc.o2.T_world_frame = vkc.o2.T_world_frame * pin.exp6(
            pin.Motion(rng.normal(size=6) * 1e-4)
        )
        vkc.update(DT)
        for value in (vkc.feature_coordinates, vkc.Jf_inv, vkc.H, vkc.J_rel):
            assert np.all(np.isfinite(value))
        assert math.isfinite(vkc.residual)


def test_cartesian_near_gimbal_lock_keeps_running() -> None:
    rng = np.random.default_rng(60)
    n = 6
    o1, o2 = frames(n)
    o1.J_world_frame[:] = rng.normal(size=(6, n))
    o2.J_world_frame[:] = rng.normal(size=(6, n))
    vkc = VirtualKinematicChain("VKC", o1, o2, cartesian(), n)
    o2.T_world_frame = vkc.pose(np.array([0.2, -0.1, 0.3, 0.4, math.pi / 2 - 1e-9, -0.3]))
    vkc.initialize()
    assert vkc.residual < 1e-10
    assert vkc.near_singular
    assert vkc.rcond < vkc.singular_rcond
    assert np.all(np.isfinite(vkc.H))
    vkc.set_joint_velocities(rng.normal(size=n))
    vkc.update(DT)
    assert vkc.near_singular
    for value in (vkc.feature_coordinates, vkc.Jf_inv, vkc.H):
        assert np.all(np.isfinite(value))
    # damped: Jf⁻¹ stays bounded although Jf is (nearly) rank deficient
    assert np.abs(vkc.Jf_inv).max() < 1e4
    _run_through(vkc, rng)


def test_cartesian_through_gimbal_lock_keeps_running() -> None:
    n = 2
    o1, o2 = frames(n)
    vkc = VirtualKinematicChain("VKC", o1, o2, cartesian(), n)
    chi = np.array([0.2, -0.1, 0.3, 0.4, 0.0, -0.3])
    for k, ry in enumerate(np.linspace(math.pi / 2 - 0.01, math.pi / 2 + 0.01, 41)):
        chi[4] = ry
        o2.T_world_frame = vkc.pose(chi)
        vkc.update(DT)
        for value in (vkc.feature_coordinates, vkc.Jf_inv, vkc.H, vkc.J_rel):
            assert np.all(np.isfinite(value)), k
        assert math.isfinite(vkc.residual)
    # away from the singularity again, the loop is closed
    chi[4] = math.pi / 2 + 0.2
    o2.T_world_frame = vkc.pose(chi)
    for _ in range(3):
        vkc.update(DT)
    assert vkc.residual < 1e-10


def test_spherical_at_the_pole_keeps_running() -> None:
    rng = np.random.default_rng(61)
    n = 4
    o1, o2 = frames(n)
    o2.J_world_frame[:] = rng.normal(size=(6, n))
    vkc = VirtualKinematicChain("VKC", o1, o2, spherical(), n)
    o2.T_world_frame = vkc.pose(np.array([0.3, 0.0, 0.5, 0.2, -0.4, 0.1]))
    vkc.initialize()
    assert vkc.residual < 1e-10
    assert vkc.near_singular
    assert np.all(np.isfinite(vkc.H))
    _run_through(vkc, rng)


def test_regular_pose_is_not_near_singular() -> None:
    vkc, _ = placed_vkc("cartesian", np.random.default_rng(62))
    vkc.initialize()
    assert not vkc.near_singular
    assert vkc.rcond > vkc.singular_rcond


# -------------------------------------------------------------------------- validation
def _joints(n: int) -> tuple[VirtualJoint, ...]:
    return tuple(VirtualJoint(f"j{i}", "rotation", "xyz"[i % 3]) for i in range(n))


@pytest.mark.parametrize("n", [0, 1, 5])
def test_chain_needs_six_joints(n: int) -> None:
    with pytest.raises(ValueError, match=rf"chain 'short' has {n} virtual joints.*at least 6"):
        ChainDefinition("short", _joints(n))


def test_chain_with_six_or_more_joints_is_accepted() -> None:
    assert len(ChainDefinition("six", _joints(6)).feature_names) == 6
    assert len(ChainDefinition("eight", _joints(8)).feature_names) == 8


def test_chain_rejects_duplicate_names() -> None:
    joints = (*_joints(5), VirtualJoint("j2", "translation", "x"))
    with pytest.raises(ValueError, match=r"chain 'dup': duplicate feature coordinate.*j2"):
        ChainDefinition("dup", joints)


@pytest.mark.parametrize("axis", ["w", "X", "+x", "", "xy"])
def test_virtual_joint_rejects_bad_axis(axis: str) -> None:
    with pytest.raises(ValueError, match=r"virtual joint 'a': axis must be one of x, y, z"):
        VirtualJoint("a", "rotation", axis)


@pytest.mark.parametrize("kind", ["revolute", "prismatic", "screw", ""])
def test_virtual_joint_rejects_bad_kind(kind: str) -> None:
    with pytest.raises(ValueError, match=r"virtual joint 'a': kind must be 'translation' or"):
        VirtualJoint("a", kind, "x")  # type: ignore[arg-type]


def test_vkc_rejects_initial_values_of_wrong_length() -> None:
    with pytest.raises(ValueError, match=r"VKC 'V': initial feature coordinates need 6 values"):
        VirtualKinematicChain("V", *frames(), cartesian(), 0, initial=[0.0] * 5)
