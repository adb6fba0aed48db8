"""Measurement models ``z = h(q, χu)`` and their Jacobians ``∂h/∂χu`` (analytic).

A laser distance sensor measures the length ``t`` of its beam (from the laser frame's
origin ``p`` along its +z axis ``u``) to the first surface hit. The model predicts it from
the ESTIMATED geometry of the uncertain objects, analytically for cylinders:

In the cylinder's own frame (centre ``c``, rotation ``R``, axis z, radius r, half length
ℓ): ``p_b = Rᵀ (p − c)``, ``u_b = Rᵀ u``; with ``(·)⊥`` the xy part,
``|p_b⊥ + t u_b⊥|² = r²`` gives the first root ``t ≥ 0`` (from outside) and the hit counts
if ``|p_bz + t u_bz| ≤ ℓ``. With ``s = (p_b + t u_b)⊥`` (the radial vector at the hit),
implicit differentiation gives ``∂t/∂p_b = −sᵀ / (s · u_b)``, hence for a translation of the
cylinder's centre ``∂t/∂c = (R s)ᵀ / (s · u_b)``. A coordinate ``χu_k`` translating the
object along the world axis ``a_k`` has ``∂t/∂χu_k = (R s) · a_k / (s · u_b)``. The caps
are not modelled (a beam hitting a cap counts as a predicted miss).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from studio.estimation.uncertainty import UncertainObject
from studio.spatial import FloatArray


@dataclass
class Prediction:
    """A predicted distance ``t`` [m] and ``∂t/∂χu`` (nu,) of the stacked coordinates."""

    distance: float
    jacobian_u: FloatArray
    body: str
    #: ``∂²h/∂χu²`` (nu × nu) when asked for (second-order filter), else None
    hessian_u: FloatArray | None = None


def ray_cylinder(
    origin: FloatArray,
    direction: FloatArray,
    T_world_cylinder: pin.SE3,
    radius: float,
    half_length: float,
) -> tuple[float, FloatArray] | None:
    """First hit of a ray on a cylinder's side: distance ``t`` and ``∂t/∂c`` (3,, world).

    ``direction`` must have unit length. Returns None when the ray misses the side (or
    starts inside the cylinder).
    """
    R = T_world_cylinder.rotation
    p = R.T @ (origin - T_world_cylinder.translation)
    u = R.T @ direction
    a = u[0] * u[0] + u[1] * u[1]
    if a < 1e-14:
        return None
    b = p[0] * u[0] + p[1] * u[1]
    c = p[0] * p[0] + p[1] * p[1] - radius * radius
    if c < 0.0:
        return None  # the origin is inside the cylinder
    discriminant = b * b - a * c
    if discriminant < 0.0:
        return None
    t = (-b - math.sqrt(discriminant)) / a
    if t < 0.0:
        return None
    z = p[2] + t * u[2]
    if abs(z) > half_length:
        return None
    s = np.array([p[0] + t * u[0], p[1] + t * u[1], 0.0])
    s_dot_u = float(s @ u)
    if s_dot_u >= 0.0:
        return None  # grazing
    return t, (R @ s) / s_dot_u


class LaserDistanceModel:
    """``h``: the beam length to the nearest estimated cylinder of the uncertain objects.

    Args:
        objects: the uncertain objects (only their cylinder shapes are modelled).
        n_uncertain: size of the stacked ``χu``.
        max_range: beyond it, a predicted hit counts as a miss [m].
    """

    def __init__(
        self, objects: list[UncertainObject], n_uncertain: int, max_range: float = math.inf
    ) -> None:
        self.objects = objects
        self.n_uncertain = n_uncertain
        self.max_range = max_range
        self._cylinders = [
            (obj, shape.T_base_shape, shape.radius, shape.length / 2.0)
            for obj in objects
            for shape in obj.obj.shapes
            if shape.kind == "cylinder"
        ]

    @property
    def modelled(self) -> bool:
        """Whether any uncertain object has a shape this model predicts."""
        return bool(self._cylinders)

    def predict(
        self,
        origin: FloatArray,
        direction: FloatArray,
        poses: dict[str, pin.SE3],
        *,
        hessian: bool = False,
        step: float = 1e-4,
    ) -> Prediction | None:
        """Predicted distance from the objects at ``poses`` (name → ``T_world_base``).

        With ``hessian``, also ``∂²h/∂χu²`` of the object hit, by central differences of
        the analytic Jacobian (step ``step`` [m]; zero where a shifted beam misses).
        """
        best = self._predict(origin, direction, poses)
        if best is None or not hessian:
            return best
        obj = next(o for o in self.objects if o.name == best.body)
        n = self.n_uncertain
        H = np.zeros((n, n))
        base = poses[obj.name]
        shifted = dict(poses)
        for local, column in enumerate(range(obj.columns.start, obj.columns.stop)):
            rows = []
            for sign in (1.0, -1.0):
                T = base.copy()
                T.translation = base.translation + sign * step * obj.directions[:, local]
                shifted[obj.name] = T
                other = self._predict(origin, direction, shifted)
                rows.append(None if other is None or other.body != obj.name else other)
            if rows[0] is not None and rows[1] is not None:
                H[:, column] = (rows[0].jacobian_u - rows[1].jacobian_u) / (2.0 * step)
        best.hessian_u = 0.5 * (H + H.T)
        return best

    def _predict(
        self, origin: FloatArray, direction: FloatArray, poses: dict[str, pin.SE3]
    ) -> Prediction | None:
        best: Prediction | None = None
        for obj, T_base_shape, radius, half_length in self._cylinders:
            hit = ray_cylinder(origin, direction, poses[obj.name] * T_base_shape, radius,
                               half_length)
            if hit is None:
                continue
            t, d_centre = hit
            if t > self.max_range or (best is not None and t >= best.distance):
                continue
            jacobian = np.zeros(self.n_uncertain)
            jacobian[obj.columns] = d_centre @ obj.directions
            best = Prediction(t, jacobian, obj.name)
        return best


def ray_cylinder_batch(
    origins: FloatArray,
    directions: FloatArray,
    T_world_cylinder: pin.SE3,
    radius: float,
    half_length: float,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`ray_cylinder` for N rays at once: distances (N,), ``∂t/∂c`` (N × 3) and a
    boolean mask of the rays that hit (distances and gradients are 0 where not)."""
    R = T_world_cylinder.rotation
    p = (origins - T_world_cylinder.translation) @ R
    u = directions @ R
    a = u[:, 0] ** 2 + u[:, 1] ** 2
    b = p[:, 0] * u[:, 0] + p[:, 1] * u[:, 1]
    c = p[:, 0] ** 2 + p[:, 1] ** 2 - radius * radius
    discriminant = b * b - a * c
    valid = (a > 1e-14) & (c >= 0.0) & (discriminant >= 0.0)
    safe_a = np.where(valid, a, 1.0)
    t = np.where(valid, (-b - np.sqrt(np.maximum(discriminant, 0.0))) / safe_a, 0.0)
    z = p[:, 2] + t * u[:, 2]
    s = p[:, :2] + t[:, None] * u[:, :2]
    s_dot_u = np.sum(s * u[:, :2], axis=1)
    valid &= (t >= 0.0) & (np.abs(z) <= half_length) & (s_dot_u < 0.0)
    s3 = np.zeros_like(p)
    s3[:, :2] = s
    gradient = (s3 @ R.T) / np.where(valid, s_dot_u, -1.0)[:, None]
    gradient[~valid] = 0.0
    return np.where(valid, t, 0.0), gradient, valid
