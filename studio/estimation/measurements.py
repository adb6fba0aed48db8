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
object along the world axis ``a_k`` has ``∂t/∂χu_k = (R s) · a_k / (s · u_b)``. The beam
itself moves with the laser: ``∂t/∂p = −g`` and ``∂t/∂u = −t g`` (``g = ∂t/∂c``), so a
rigid motion ``[v; ω]`` of the laser changes ``t`` by ``−g · (v + ω × x)`` with ``x`` the
hit point; uncertain robot bases carrying a laser enter that way
(:class:`LaserDistanceModel`). The caps are not modelled (a beam hitting a cap counts as a
predicted miss).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from studio.estimation.uncertainty import UncertainBody, UncertainObject
from studio.scene.objects import SceneObject
from studio.spatial import FloatArray


@dataclass
class Prediction:
    """A predicted distance ``t`` [m] and ``∂t/∂χu`` (nu,) of the stacked coordinates."""

    distance: float
    jacobian_u: FloatArray
    body: str
    #: ``∂²h/∂χu²`` (nu × nu) when asked for (second-order filter), else None
    hessian_u: FloatArray | None = None
    #: whether the object hit or the laser's carrier is uncertain (else ``jacobian_u`` = 0)
    informative: bool = True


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
    """``h``: the beam length to the nearest cylinder of the scene, at the estimated poses.

    The cylinders are those of the uncertain objects (at their estimated poses) and of the
    certain objects (at their nominal poses): a beam from a laser on a robot whose base is
    uncertain observes that base on a known barrel too. A prediction is informative when
    the cylinder hit or the laser's carrier has uncertainty coordinates.

    Jacobian (docs/estimation.md): with ``g = ∂t/∂c = (R s) / (s · u_b)`` and ``x`` the hit
    point, a coordinate moving the cylinder by the world twist ``[v_c; ω_c]`` (a column of
    its ``Ju``) and the laser by ``[v_l; ω_l]`` (a column of its carrier's ``Ju``) changes
    the distance by the velocity of the beam relative to the surface at ``x``:

        ∂t/∂χu_k = g · (v_c + ω_c × x) − g · (v_l + ω_l × x),   g · (ω × x) = ω · (x × g).

    A translation of the object along ``a_k`` gives ``g · a_k``; of the laser's robot
    base, ``−g · a_k``.

    Args:
        bodies: the uncertain bodies (objects: their cylinder shapes are modelled; robots:
            they may carry the lasers).
        n_uncertain: size of the stacked ``χu``.
        max_range: beyond it, a predicted hit counts as a miss [m].
        certain_objects: the scene's other objects (their cylinders, at the nominal pose).
    """

    def __init__(
        self,
        bodies: Sequence[UncertainBody],
        n_uncertain: int,
        max_range: float = math.inf,
        certain_objects: Sequence[SceneObject] = (),
    ) -> None:
        self.objects = [b for b in bodies if isinstance(b, UncertainObject)]
        self.n_uncertain = n_uncertain
        self.max_range = max_range
        #: (name, the uncertain object or None, T_base_shape, radius, half length)
        self._cylinders: list[tuple[str, UncertainObject | None, SceneObject, pin.SE3,
                                    float, float]] = []
        uncertain_names = {obj.name for obj in self.objects}
        for obj in self.objects:
            self._add_cylinders(obj.obj, obj)
        for scene_object in certain_objects:
            if scene_object.name not in uncertain_names:
                self._add_cylinders(scene_object, None)

    def _add_cylinders(self, scene_object: SceneObject, uncertain: UncertainObject | None
                       ) -> None:
        for shape in scene_object.shapes:
            if shape.kind == "cylinder":
                self._cylinders.append((scene_object.name, uncertain, scene_object,
                                        shape.T_base_shape, shape.radius, shape.length / 2.0))

    def cylinders(self) -> list[tuple[str, UncertainObject | None, SceneObject, pin.SE3,
                                      float, float]]:
        """The modelled cylinders: (object name, its uncertain object or None, the object,
        ``T_base_shape``, radius [m], half length [m])."""
        return self._cylinders

    @property
    def modelled(self) -> bool:
        """Whether any object has a shape this model predicts."""
        return bool(self._cylinders)

    def predict(
        self,
        origin: FloatArray,
        direction: FloatArray,
        poses: Mapping[str, pin.SE3],
        *,
        carrier: UncertainBody | None = None,
        hessian: bool = False,
        step: float = 1e-4,
    ) -> Prediction | None:
        """Predicted distance of the beam (``origin``, unit ``direction``: world, at the
        poses given) from the objects at ``poses`` (name → ``T_world_base`` of the uncertain
        objects, and of the ``carrier``: the uncertain robot carrying the laser, if any).

        With ``hessian``, also ``∂²h/∂χu²``, by central differences of the analytic
        Jacobian (step ``step`` [m, rad]; zero where a shifted beam hits elsewhere).
        """
        best = self._predict(origin, direction, poses, carrier)
        if best is None or not hessian:
            return best
        n = self.n_uncertain
        H = np.zeros((n, n))
        owners: list[UncertainBody] = [] if carrier is None else [carrier]
        hit = next((o for o in self.objects if o.name == best.body), None)
        if hit is not None and hit is not carrier:
            owners.append(hit)
        for owner in owners:
            base = poses[owner.name]
            for local in range(len(owner.coordinates)):
                rows = []
                for sign in (1.0, -1.0):
                    shifted = dict(poses)
                    T = owner.shifted(base, local, sign * step)
                    shifted[owner.name] = T
                    o, d = origin, direction
                    if owner is carrier:
                        delta = T * base.inverse()
                        o, d = delta.act(origin), delta.rotation @ direction
                    other = self._predict(o, d, shifted, carrier)
                    rows.append(None if other is None or other.body != best.body else other)
                if rows[0] is not None and rows[1] is not None:
                    column = owner.columns.start + local
                    H[:, column] = (rows[0].jacobian_u - rows[1].jacobian_u) / (2.0 * step)
        best.hessian_u = 0.5 * (H + H.T)
        return best

    def _predict(
        self,
        origin: FloatArray,
        direction: FloatArray,
        poses: Mapping[str, pin.SE3],
        carrier: UncertainBody | None,
    ) -> Prediction | None:
        best: tuple[float, FloatArray, str, UncertainObject | None] | None = None
        for name, uncertain, scene_object, T_base_shape, radius, half_length in self._cylinders:
            T_base = poses[name] if uncertain is not None else scene_object.T_world_base
            hit = ray_cylinder(origin, direction, T_base * T_base_shape, radius, half_length)
            if hit is None:
                continue
            t, d_centre = hit
            if t > self.max_range or (best is not None and t >= best[0]):
                continue
            best = (t, d_centre, name, uncertain)
        if best is None:
            return None
        t, g, name, uncertain = best
        point = origin + t * direction
        lever = np.cross(point, g)  # g · (ω × x) = ω · (x × g)
        jacobian = np.zeros(self.n_uncertain)
        if uncertain is not None:
            Ju = uncertain.jacobian_at(poses[name]) if uncertain.yaw is not None \
                else uncertain.Ju_world
            jacobian += g @ Ju[:3] + lever @ Ju[3:]
        if carrier is not None:
            T_carrier = poses.get(carrier.name, carrier.T_world_estimate)
            Ju = carrier.jacobian_at(T_carrier) if carrier.yaw is not None \
                else carrier.Ju_world
            jacobian -= g @ Ju[:3] + lever @ Ju[3:]
        return Prediction(t, jacobian, name, informative=uncertain is not None
                          or carrier is not None)


def ray_cylinder_batch(
    origins: FloatArray,
    directions: FloatArray,
    T_world_cylinder: pin.SE3,
    radius: float,
    half_length: float,
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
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
