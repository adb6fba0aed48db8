"""Tests for the ready virtual kinematic chains of :mod:`studio.tasks.library`.

Checked for every chain of ``CHAINS``: the chain Jacobian ``Jf`` (pinocchio ``LOCAL``, tip
frame) against finite differences of the chain pose, the geometry the docstrings promise
(what the feature coordinates mean), and the closed-form initial guesses.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pinocchio as pin
import pytest

from studio.scene.frames import ObjectFrame
from studio.tasks.library import (
    CHAINS,
    cartesian,
    cylindrical,
    distance,
    laser_on_cylinder,
    laser_on_plane,
    make_chain,
    spherical,
    xyz_euler_angles,
)
from studio.tasks.vkc import ChainDefinition, VirtualKinematicChain

H = 1e-6  # finite-difference step
PI = math.pi
FloatArray = np.ndarray


def Rx(a: float) -> FloatArray:
    return np.asarray(pin.utils.rotate("x", a))


def Ry(a: float) -> FloatArray:
    return np.asarray(pin.utils.rotate("y", a))


def Rz(a: float) -> FloatArray:
    return np.asarray(pin.utils.rotate("z", a))


def standalone(chain: ChainDefinition) -> VirtualKinematicChain:
    """A VKC between two hand-placed object frames, without robot joints."""
    o1 = ObjectFrame("o1", "A", "base", pin.SE3.Identity())
    o2 = ObjectFrame("o2", "B", "base", pin.SE3.Identity())
    return VirtualKinematicChain("VKC", o1, o2, chain, 0)


def sample_chi(name: str, rng: np.random.Generator) -> FloatArray:
    """Feature coordinates of chain ``name`` well away from its singularities."""
    u = rng.uniform
    rot = [u(-3.0, 3.0), u(-1.2, 1.2), u(-3.0, 3.0)]
    if name == "cartesian":
        return np.array([*u(-0.5, 0.5, 3), *rot])
    if name == "cylindrical":
        return np.array([u(-3.0, 3.0), u(0.1, 0.8), u(-0.5, 0.5), *rot])
    if name == "spherical":
        return np.array([u(-3.0, 3.0), u(0.3, PI - 0.3), u(0.1, 0.8), *rot])
    if name == "distance":
        return np.array([u(-3.0, 3.0), u(-1.2, 1.2), u(0.1, 0.8), *rot])
    if name == "laser_on_plane":
        return np.array([*u(-0.5, 0.5, 2), u(-1.0, 1.0), u(-1.0, 1.0), u(-3.0, 3.0), u(0.1, 0.8)])
    if name == "laser_on_cylinder":
        return np.array(
            [u(-3.0, 3.0), u(-0.5, 0.5), u(-1.0, 1.0), u(-1.0, 1.0), u(-3.0, 3.0), u(0.1, 0.8)]
        )
    raise AssertionError(name)


def finite_difference_jacobian(vkc: VirtualKinematicChain, chi: FloatArray) -> FloatArray:
    """Columns ``log6(T(χ)⁻¹ T(χ ± h e_k)) / (±h)``, central differences."""
    T = vkc.pose(chi)
    J = np.zeros((6, chi.shape[0]))
    for k in range(chi.shape[0]):
        step = np.zeros_like(chi)
        step[k] = H
        plus = pin.log6(T.actInv(vkc.pose(chi + step))).vector
        minus = pin.log6(T.actInv(vkc.pose(chi - step))).vector
        J[:, k] = (plus - minus) / (2.0 * H)
    return J


def assert_pose_close(A: pin.SE3, B: pin.SE3, tol: float) -> None:
    np.testing.assert_allclose(A.rotation, B.rotation, atol=tol, rtol=0)
    np.testing.assert_allclose(A.translation, B.translation, atol=tol, rtol=0)


# ------------------------------------------------------------------------- Jacobians
@pytest.mark.parametrize("name", list(CHAINS))
def test_chain_jacobian_matches_finite_differences(name: str) -> None:
    rng = np.random.default_rng(list(CHAINS).index(name))
    vkc = standalone(CHAINS[name]())
    for _ in range(5):
        chi = sample_chi(name, rng)
        np.testing.assert_allclose(
            vkc.jacobian(chi),
            finite_difference_jacobian(vkc, chi),
            atol=1e-6,
            rtol=0,
            err_msg=f"{name} at chi={chi}",
        )


@pytest.mark.parametrize("radius", [0.05, 0.3, 1.7])
def test_laser_on_cylinder_jacobian_for_other_radii(radius: float) -> None:
    rng = np.random.default_rng(7)
    vkc = standalone(laser_on_cylinder(radius))
    for _ in range(3):
        chi = sample_chi("laser_on_cylinder", rng)
        np.testing.assert_allclose(
            vkc.jacobian(chi), finite_difference_jacobian(vkc, chi), atol=1e-6, rtol=0
        )


def test_jacobian_is_not_the_world_jacobian() -> None:
    """Guard of the FD check itself: the LOCAL and the o1-frame Jacobians differ here."""
    vkc = standalone(cartesian())
    chi = np.array([0.3, -0.2, 0.1, 0.7, 0.4, -1.1])
    T = vkc.pose(chi)
    J_local = vkc.jacobian(chi)
    J_o1 = T.toActionMatrix() @ J_local
    assert not np.allclose(J_local, J_o1, atol=1e-3)
    np.testing.assert_allclose(J_local, finite_difference_jacobian(vkc, chi), atol=1e-6)


# -------------------------------------------------------------------------- geometry
def test_every_chain_has_six_named_coordinates() -> None:
    expected = {
        "cartesian": ["x", "y", "z", "rx", "ry", "rz"],
        "cylindrical": ["theta", "r", "z", "rx", "ry", "rz"],
        "spherical": ["azimuth", "polar", "radius", "rx", "ry", "rz"],
        "distance": ["alpha", "beta", "distance", "rx", "ry", "rz"],
        "laser_on_plane": ["x", "y", "beam_rx", "beam_ry", "beam_rz", "d"],
        "laser_on_cylinder": ["theta", "h", "beam_rx", "beam_ry", "beam_rz", "d"],
    }
    assert set(CHAINS) == set(expected)
    for name, factory in CHAINS.items():
        chain = factory()
        assert chain.feature_names == expected[name]
        angular = [
            n not in ("x", "y", "z", "r", "radius", "distance", "h", "d") for n in expected[name]
        ]
        np.testing.assert_array_equal(chain.angular, np.array(angular, dtype=float))


def test_cartesian_geometry() -> None:
    rng = np.random.default_rng(1)
    vkc = standalone(cartesian())
    for _ in range(5):
        chi = sample_chi("cartesian", rng)
        T = vkc.pose(chi)
        np.testing.assert_allclose(T.translation, chi[:3], atol=1e-14)
        np.testing.assert_allclose(T.rotation, Rx(chi[3]) @ Ry(chi[4]) @ Rz(chi[5]), atol=1e-14)


def test_cylindrical_geometry() -> None:
    rng = np.random.default_rng(2)
    vkc = standalone(cylindrical())
    for _ in range(5):
        theta, r, z, a, b, c = sample_chi("cylindrical", rng)
        T = vkc.pose(np.array([theta, r, z, a, b, c]))
        np.testing.assert_allclose(
            T.translation, [r * math.cos(theta), r * math.sin(theta), z], atol=1e-14
        )
        np.testing.assert_allclose(T.rotation, Rz(theta) @ Rx(a) @ Ry(b) @ Rz(c), atol=1e-14)


def test_spherical_geometry() -> None:
    rng = np.random.default_rng(3)
    vkc = standalone(spherical())
    for _ in range(5):
        az, polar, radius, a, b, c = sample_chi("spherical", rng)
        T = vkc.pose(np.array([az, polar, radius, a, b, c]))
        expected = radius * np.array(
            [math.sin(polar) * math.cos(az), math.sin(polar) * math.sin(az), math.cos(polar)]
        )
        np.testing.assert_allclose(T.translation, expected, atol=1e-14)
        assert np.linalg.norm(T.translation) == pytest.approx(radius, abs=1e-14)
        # the polar angle is measured from o1's z axis
        assert math.acos(T.translation[2] / radius) == pytest.approx(polar, abs=1e-12)
        np.testing.assert_allclose(
            T.rotation, Rz(az) @ Ry(polar) @ Rx(a) @ Ry(b) @ Rz(c), atol=1e-14
        )


def test_distance_geometry() -> None:
    rng = np.random.default_rng(4)
    vkc = standalone(distance())
    for _ in range(5):
        alpha, beta, dist, a, b, c = sample_chi("distance", rng)
        T = vkc.pose(np.array([alpha, beta, dist, a, b, c]))
        expected = dist * np.array(
            [math.cos(beta) * math.cos(alpha), math.cos(beta) * math.sin(alpha), -math.sin(beta)]
        )
        np.testing.assert_allclose(T.translation, expected, atol=1e-14)
        assert np.linalg.norm(T.translation) == pytest.approx(dist, abs=1e-14)
        np.testing.assert_allclose(
            T.rotation, Rz(alpha) @ Ry(beta) @ Rx(a) @ Ry(b) @ Rz(c), atol=1e-14
        )


def test_distance_keeps_distance_with_zero_angles_along_x() -> None:
    vkc = standalone(distance())
    T = vkc.pose(np.array([0.0, 0.0, 0.4, 0.0, 0.0, 0.0]))
    np.testing.assert_allclose(T.translation, [0.4, 0.0, 0.0], atol=1e-15)


def test_laser_on_plane_geometry() -> None:
    rng = np.random.default_rng(5)
    vkc = standalone(laser_on_plane())
    for _ in range(5):
        chi = sample_chi("laser_on_plane", rng)
        x, y, d = chi[0], chi[1], chi[5]
        T = vkc.pose(chi)
        beam = T.rotation[:, 2]  # the laser's +z axis
        spot = np.array([x, y, 0.0])
        # the laser origin is at distance d from the spot and its +z axis points at it
        assert np.linalg.norm(T.translation - spot) == pytest.approx(d, abs=1e-14)
        np.testing.assert_allclose(T.translation + d * beam, spot, atol=1e-14)
        # the laser is on the side of the plane its normal points to; the beam goes into it
        assert T.translation[2] > 0.0
        assert beam[2] < 0.0


def test_laser_on_plane_zero_beam_angles_are_perpendicular_into_the_plane() -> None:
    vkc = standalone(laser_on_plane())
    T = vkc.pose(np.array([0.12, -0.07, 0.0, 0.0, 0.0, 0.3]))
    np.testing.assert_allclose(T.rotation[:, 2], [0.0, 0.0, -1.0], atol=1e-15)
    np.testing.assert_allclose(T.translation, [0.12, -0.07, 0.3], atol=1e-15)


def test_laser_on_plane_beam_angle_tilts_the_beam() -> None:
    vkc = standalone(laser_on_plane())
    tilt = 0.4
    T = vkc.pose(np.array([0.0, 0.0, tilt, 0.0, 0.0, 0.5]))
    angle = math.acos(-T.rotation[2, 2])  # angle between the beam and −z of o1
    assert angle == pytest.approx(tilt, abs=1e-14)


@pytest.mark.parametrize("radius", [0.15, 0.4])
def test_laser_on_cylinder_geometry(radius: float) -> None:
    rng = np.random.default_rng(6)
    vkc = standalone(laser_on_cylinder(radius))
    for _ in range(5):
        chi = sample_chi("laser_on_cylinder", rng)
        theta, h, d = chi[0], chi[1], chi[5]
        T = vkc.pose(chi)
        beam = T.rotation[:, 2]
        spot = T.translation + d * beam
        np.testing.assert_allclose(
            spot, [radius * math.cos(theta), radius * math.sin(theta), h], atol=1e-14
        )
        assert math.hypot(spot[0], spot[1]) == pytest.approx(radius, abs=1e-14)
        assert math.atan2(spot[1], spot[0]) == pytest.approx(theta, abs=1e-12)
        # the laser is outside the cylinder
        assert math.hypot(T.translation[0], T.translation[1]) > radius


def test_laser_on_cylinder_zero_beam_angles_are_perpendicular_into_the_surface() -> None:
    radius, theta, h, d = 0.2, 0.7, 0.1, 0.25
    vkc = standalone(laser_on_cylinder(radius))
    T = vkc.pose(np.array([theta, h, 0.0, 0.0, 0.0, d]))
    inward = -np.array([math.cos(theta), math.sin(theta), 0.0])
    np.testing.assert_allclose(T.rotation[:, 2], inward, atol=1e-15)
    np.testing.assert_allclose(T.translation, -(radius + d) * inward + [0, 0, h], atol=1e-15)


@pytest.mark.parametrize("radius", [0.0, -0.1, math.inf, math.nan])
def test_laser_on_cylinder_rejects_bad_radius(radius: float) -> None:
    with pytest.raises(ValueError, match="radius must be positive"):
        laser_on_cylinder(radius)


# --------------------------------------------------------------------- initial guesses
def test_xyz_euler_angles_inverts_rx_ry_rz() -> None:
    rng = np.random.default_rng(8)
    for _ in range(20):
        a, b, c = rng.uniform(-3.0, 3.0), rng.uniform(-1.5, 1.5), rng.uniform(-3.0, 3.0)
        np.testing.assert_allclose(xyz_euler_angles(Rx(a) @ Ry(b) @ Rz(c)), [a, b, c], atol=1e-12)


@pytest.mark.parametrize("factory", [cartesian, cylindrical], ids=["cartesian", "cylindrical"])
def test_initial_guess_reproduces_chi(factory: Callable[[], ChainDefinition]) -> None:
    chain = factory()
    assert chain.initial_guess is not None
    vkc = standalone(chain)
    rng = np.random.default_rng(9)
    for _ in range(20):
        chi = sample_chi(chain.name, rng)
        np.testing.assert_allclose(chain.initial_guess(vkc.pose(chi)), chi, atol=1e-12)


# ------------------------------------------------------------------------ make_chain
def test_make_chain_by_name_and_parameters() -> None:
    assert make_chain("cartesian").name == "cartesian"
    vkc = standalone(make_chain("laser_on_cylinder", radius=0.5))
    T = vkc.pose(np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0]))  # d = 0: the laser at the spot
    np.testing.assert_allclose(T.translation, [0.5, 0.0, 0.0], atol=1e-15)


def test_make_chain_errors() -> None:
    with pytest.raises(ValueError, match=r"unknown VKC chain 'helix'.*cartesian"):
        make_chain("helix")
    with pytest.raises(ValueError, match="chain 'cartesian'"):
        make_chain("cartesian", radius=0.1)
