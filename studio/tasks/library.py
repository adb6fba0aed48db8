"""Ready virtual kinematic chains.

Each chain runs from object frame o1 to object frame o2; the order of the joints is the
order of the feature coordinates. Angles are in rad, lengths in m.

=====================  ===================================================================
chain                  feature coordinates (o1 → o2)
=====================  ===================================================================
``cartesian``          ``x y z`` translation of o2 in o1, then ``rx ry rz`` rotations
                       (R = Rx·Ry·Rz; singular when ``ry`` = ±π/2)
``cylindrical``        ``theta`` about o1's z, radius ``r`` along the turned x, height
                       ``z``, then ``rx ry rz`` (singular at r = 0)
``spherical``          ``azimuth`` about z, ``polar`` angle from z, ``radius``, then
                       ``rx ry rz`` (singular at the poles polar = 0, π)
``distance``           the "keep distance" chain: two angles ``alpha`` (about z) and
                       ``beta`` (about the turned y) pointing an x axis at o2, the
                       ``distance`` along it, then ``rx ry rz`` (regular when o2 lies
                       roughly in o1's x–y plane)
``laser_on_plane``     o1 = a frame on the plane (z = normal), o2 = the laser (beam along
                       its +z): spot ``x y`` on the plane, beam angles ``beam_rx beam_ry
                       beam_rz`` (zero = beam perpendicular into the plane) and the beam
                       length ``d`` from the laser to the spot
``laser_on_cylinder``  o1 = a frame on the cylinder's axis (z = axis), o2 = the laser: spot
                       angle ``theta`` and height ``h`` on the cylinder of the given
                       radius, beam angles (zero = beam perpendicular into the surface),
                       beam length ``d``
=====================  ===================================================================
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from studio.spatial import FloatArray
from studio.tasks.vkc import ChainDefinition, VirtualJoint


def _rotations(prefix: str = "r") -> tuple[VirtualJoint, ...]:
    return (
        VirtualJoint(f"{prefix}x", "rotation", "x"),
        VirtualJoint(f"{prefix}y", "rotation", "y"),
        VirtualJoint(f"{prefix}z", "rotation", "z"),
    )


def xyz_euler_angles(R: FloatArray) -> FloatArray:
    """Angles ``(a, b, c)`` [rad] with ``R = Rx(a) Ry(b) Rz(c)``."""
    b = math.asin(max(-1.0, min(1.0, float(R[0, 2]))))
    a = math.atan2(-float(R[1, 2]), float(R[2, 2]))
    c = math.atan2(-float(R[0, 1]), float(R[0, 0]))
    return np.array([a, b, c])


def _cartesian_guess(T: pin.SE3) -> FloatArray:
    return np.concatenate([T.translation, xyz_euler_angles(T.rotation)])


def cartesian() -> ChainDefinition:
    """Translation ``x y z`` then rotations ``rx ry rz`` (the full relative pose)."""
    return ChainDefinition(
        "cartesian",
        (
            VirtualJoint("x", "translation", "x"),
            VirtualJoint("y", "translation", "y"),
            VirtualJoint("z", "translation", "z"),
            *_rotations(),
        ),
        description="position x, y, z of o2 in o1 [m], then angles rx, ry, rz [rad]",
        initial_guess=_cartesian_guess,
    )


def _cylindrical_guess(T: pin.SE3) -> FloatArray:
    p = T.translation
    theta = math.atan2(float(p[1]), float(p[0]))
    R_theta = pin.utils.rotate("z", theta)
    angles = xyz_euler_angles(R_theta.T @ T.rotation)
    return np.array([theta, math.hypot(float(p[0]), float(p[1])), float(p[2]), *angles])


def cylindrical() -> ChainDefinition:
    """Angle ``theta`` about z, radius ``r``, height ``z``, then rotations ``rx ry rz``."""
    return ChainDefinition(
        "cylindrical",
        (
            VirtualJoint("theta", "rotation", "z"),
            VirtualJoint("r", "translation", "x"),
            VirtualJoint("z", "translation", "z"),
            *_rotations(),
        ),
        description="cylindrical coordinates theta [rad], r, z [m] of o2, then rx, ry, rz [rad]",
        initial_guess=_cylindrical_guess,
    )


def spherical() -> ChainDefinition:
    """``azimuth`` about z, ``polar`` angle from z, ``radius``, then rotations ``rx ry rz``."""
    return ChainDefinition(
        "spherical",
        (
            VirtualJoint("azimuth", "rotation", "z"),
            VirtualJoint("polar", "rotation", "y"),
            VirtualJoint("radius", "translation", "z"),
            *_rotations(),
        ),
        description="spherical coordinates azimuth, polar [rad], radius [m], then rx, ry, rz",
    )


def distance() -> ChainDefinition:
    """The keep-distance chain: ``alpha``, ``beta``, ``distance``, then ``rx ry rz``."""
    return ChainDefinition(
        "distance",
        (
            VirtualJoint("alpha", "rotation", "z"),
            VirtualJoint("beta", "rotation", "y"),
            VirtualJoint("distance", "translation", "x"),
            *_rotations(),
        ),
        description="two angles alpha, beta [rad] aiming at o2, the distance [m], rx, ry, rz",
    )


def _beam(T_before: pin.SE3) -> tuple[VirtualJoint, ...]:
    """Beam angles at the spot (after the fixed ``T_before``), then the beam length ``d``."""
    return (
        VirtualJoint("beam_rx", "rotation", "x", T_before=T_before),
        VirtualJoint("beam_ry", "rotation", "y"),
        VirtualJoint("beam_rz", "rotation", "z"),
        VirtualJoint("d", "translation", "-z"),
    )


def laser_on_plane() -> ChainDefinition:
    """Spot ``x y`` on the plane of o1, beam angles, beam length ``d`` to the laser o2."""
    # the flip makes zero beam angles mean "beam perpendicular into the plane"
    flip = pin.SE3(pin.utils.rotate("x", math.pi), np.zeros(3))
    return ChainDefinition(
        "laser_on_plane",
        (
            VirtualJoint("x", "translation", "x"),
            VirtualJoint("y", "translation", "y"),
            *_beam(flip),
        ),
        description="laser spot x, y on o1's plane [m], beam angles [rad], beam length d [m]",
    )


def laser_on_cylinder(radius: float = 0.15) -> ChainDefinition:
    """Spot ``theta``, ``h`` on a cylinder about o1's z axis, beam angles, beam length ``d``."""
    if not (math.isfinite(radius) and radius > 0):
        raise ValueError(f"laser_on_cylinder: radius must be positive, got {radius}")
    # from the axis out to the surface, then turn z to point into the surface
    to_surface = pin.SE3(pin.utils.rotate("y", -math.pi / 2), np.array([radius, 0.0, 0.0]))
    return ChainDefinition(
        "laser_on_cylinder",
        (
            VirtualJoint("theta", "rotation", "z"),
            VirtualJoint("h", "translation", "z"),
            *_beam(to_surface),
        ),
        description=(
            f"laser spot angle theta [rad] and height h [m] on a cylinder of radius {radius:g} m, "
            "beam angles [rad], beam length d [m]"
        ),
    )


CHAINS: dict[str, Callable[..., ChainDefinition]] = {
    "cartesian": cartesian,
    "cylindrical": cylindrical,
    "spherical": spherical,
    "distance": distance,
    "laser_on_plane": laser_on_plane,
    "laser_on_cylinder": laser_on_cylinder,
}


def make_chain(kind: str, **parameters: float) -> ChainDefinition:
    """A ready chain by name (``cartesian``, ...), with its parameters (``radius``)."""
    if kind not in CHAINS:
        raise ValueError(f"unknown VKC chain {kind!r}; ready chains: {', '.join(CHAINS)}")
    try:
        return CHAINS[kind](**parameters)
    except TypeError as error:
        raise ValueError(f"chain {kind!r}: {error}") from error
