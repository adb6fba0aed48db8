"""Uncertainty coordinates ``χu``: virtual joints between a body's nominal base and its
estimated (or true) base. A body is an object or a robot (its base, docs/estimation.md).

An uncertain body carries named coordinates: translations of its base along world axes
(``x``, ``y``, ``z``) [m] and at most one rotation ``yaw`` about the world z axis through
the (translated) base origin [rad]:

    T_world_base(χu) = [Rz(ψ) R_nominal,  p_nominal + Σ_k χu_k a_k]

(``ψ`` the yaw coordinate, 0 without one; the translations do not depend on the yaw, so
the coordinates commute). The body's own nominal pose (the project's) is never changed:
the estimated pose ``T_world_estimate`` lives beside it, and the object frames on the body
follow the estimate (the tasks act relative to what is believed). The simulation's truth
``T_world_true`` (nominal + the project's ``truth`` offsets) is used only by simulated
sensors and reports.

``Ju`` of a frame on the body (pinocchio ``WORLD`` convention, ``[v; ω]`` with ``v`` the
velocity of the body point at the world origin) is the same for every frame on the body:

* a translation along ``a_k`` moves every point by ``a_k``: column ``[a_k; 0]``;
* the yaw turns every point ``x`` about the vertical through the base origin ``c``:
  ``ẋ = e_z × (x − c)``, so at the world origin ``v = −e_z × c = c × e_z``: column
  ``[c × e_z; e_z]`` (it depends on ``χu`` through ``c``; :attr:`UncertainBody.Ju_world`
  is refreshed in place when the estimate moves).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pinocchio as pin

from studio.scene.frames import ObjectFrame
from studio.scene.objects import SceneObject
from studio.spatial import FloatArray

ProcessModel = Literal["constant", "constant_velocity"]
UNCERTAINTY_AXES: dict[str, tuple[float, float, float]] = {
    "x": (1.0, 0.0, 0.0),
    "y": (0.0, 1.0, 0.0),
    "z": (0.0, 0.0, 1.0),
}
#: the rotation coordinate: yaw about the world z axis through the base origin [rad]
YAW = "yaw"
_E_Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class UncertaintyCoordinate:
    """One uncertainty coordinate of a body: a translation of its base along a world axis
    [m], or its yaw about the world z axis through the base origin [rad].

    Attributes:
        name: the coordinate's name on its body (``x``); reported as ``Body.name``.
        axis: ``x``, ``y``, ``z`` (world axes) or ``yaw``.
        initial: the initial estimate [m, rad] (offset from the nominal pose).
        sigma: the initial standard deviation [m, rad].
        process: ``constant`` (a random walk of ``process_noise`` [m/√s]) or
            ``constant_velocity`` (white acceleration noise of ``process_noise`` [m/s^1.5]).
        process_noise: see ``process``; 0 = the coordinate does not change.
        velocity: initial velocity estimate [m/s] (``constant_velocity`` only).
        velocity_sigma: its standard deviation [m/s] (``constant_velocity`` only).
        truth: the true offset [m] in simulation (None: = the initial estimate).
        truth_velocity: the true constant velocity [m/s] in simulation.
    """

    name: str
    axis: str
    initial: float = 0.0
    sigma: float = 0.01
    process: ProcessModel = "constant"
    process_noise: float = 0.0
    velocity: float = 0.0
    velocity_sigma: float = 0.0
    truth: float | None = None
    truth_velocity: float = 0.0

    def __post_init__(self) -> None:
        if self.axis not in UNCERTAINTY_AXES and self.axis != YAW:
            raise ValueError(
                f"uncertainty coordinate {self.name!r}: axis must be x, y, z or yaw, "
                f"got {self.axis!r}"
            )
        if self.process not in ("constant", "constant_velocity"):
            raise ValueError(
                f"uncertainty coordinate {self.name!r}: process must be 'constant' or "
                f"'constant_velocity', got {self.process!r}"
            )
        values = {
            "initial": self.initial,
            "sigma": self.sigma,
            "process_noise": self.process_noise,
            "velocity": self.velocity,
            "velocity_sigma": self.velocity_sigma,
            "truth_velocity": self.truth_velocity,
        }
        if self.truth is not None:
            values["truth"] = self.truth
        for key, value in values.items():
            if not math.isfinite(value):
                raise ValueError(f"uncertainty coordinate {self.name!r}: {key} must be finite")
        for key in ("sigma", "process_noise", "velocity_sigma"):
            if values[key] < 0:
                raise ValueError(f"uncertainty coordinate {self.name!r}: {key} must be ≥ 0")

    @property
    def is_rotation(self) -> bool:
        return self.axis == YAW

    @property
    def direction(self) -> FloatArray:
        """The world axis of a translation (zero for the yaw)."""
        return np.array(UNCERTAINTY_AXES.get(self.axis, (0.0, 0.0, 0.0)))

    @property
    def true_offset(self) -> float:
        return self.initial if self.truth is None else self.truth

    @property
    def state_size(self) -> int:
        """Entries of the filter state: 1 (position) or 2 (position, velocity)."""
        return 2 if self.process == "constant_velocity" else 1


def _yaw_rotation(angle: float) -> FloatArray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class UncertainBody:
    """A body (object or robot base) with uncertainty coordinates (module docstring).

    Args:
        name: the body's name in the scene.
        kind: ``object`` or ``robot`` (for messages and reports).
        T_world_nominal: the nominal base pose (copied; never changed).
        coordinates: its uncertainty coordinates (at most one ``yaw``).
        columns: the entries of the scene's stacked ``χu`` that belong to this body.
        n_uncertain: size of the stacked ``χu``.

    Attributes:
        T_world_estimate: the base at ``χ̂u`` (updated in place by :meth:`apply_estimate`).
        T_world_true: the base at the simulation's truth (:meth:`set_truth_time`).
        directions: 3 × k, the world axes of the translations (zero column for the yaw).
        Ju_world: 6 × nu, ``Ju`` of every frame on the body at ``χ̂u`` (a buffer).
    """

    def __init__(
        self,
        name: str,
        kind: str,
        T_world_nominal: pin.SE3,
        coordinates: Sequence[UncertaintyCoordinate],
        columns: slice,
        n_uncertain: int,
    ) -> None:
        names = [c.name for c in coordinates]
        if not names:
            raise ValueError(f"{kind} {name!r}: uncertainty needs at least one coordinate")
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise ValueError(f"{kind} {name!r}: duplicate uncertainty coordinate {duplicates}")
        yaws = [i for i, c in enumerate(coordinates) if c.is_rotation]
        if len(yaws) > 1:
            raise ValueError(f"{kind} {name!r}: at most one yaw coordinate, got {len(yaws)}")
        if columns.stop - columns.start != len(names):
            raise ValueError(f"{kind} {name!r}: {len(names)} coordinates but columns {columns}")
        self.name = name
        self.kind = kind
        self.coordinates = list(coordinates)
        self.columns = columns
        self.n_uncertain = n_uncertain
        #: local index of the yaw coordinate (None: translations only)
        self.yaw: int | None = yaws[0] if yaws else None
        #: the nominal pose (a copy: the project's value)
        self.T_world_nominal: pin.SE3 = T_world_nominal.copy()
        self.T_world_estimate: pin.SE3 = T_world_nominal.copy()
        self.T_world_true: pin.SE3 = T_world_nominal.copy()
        self.directions: FloatArray = np.array([c.direction for c in coordinates]).T
        self.Ju_world: FloatArray = np.zeros((6, n_uncertain))
        self.Ju_world[:3, columns] = self.directions
        if self.yaw is not None:
            self.Ju_world[3:, columns.start + self.yaw] = _E_Z
        self._true_offsets: FloatArray = np.array([c.true_offset for c in coordinates])
        self._true_velocities: FloatArray = np.array([c.truth_velocity for c in coordinates])
        self._refresh_yaw_column(self.Ju_world, self.T_world_estimate)
        self.set_truth_time(0.0)

    # ---------------------------------------------------------------------- coordinates
    @property
    def qualified_names(self) -> list[str]:
        return [f"{self.name}.{c.name}" for c in self.coordinates]

    def true_values(self, t: float) -> FloatArray:
        """The true coordinates at time ``t`` (offset + velocity · t)."""
        return self._true_offsets + self._true_velocities * t

    def set_truth_time(self, t: float) -> None:
        """Place ``T_world_true`` at time ``t``."""
        self.T_world_true = self.pose_at(self.true_values(t))

    def pose_at(self, chi_u: FloatArray) -> pin.SE3:
        """``T_world_base`` at this body's coordinates ``chi_u`` (k,)."""
        T = self.T_world_nominal.copy()
        self._place(T, chi_u)
        return T

    def _place(self, T: pin.SE3, chi_u: FloatArray) -> None:
        """Write the base pose at ``chi_u`` into ``T`` (in place)."""
        nominal = self.T_world_nominal
        T.translation = nominal.translation + self.directions @ chi_u
        if self.yaw is not None:
            T.rotation = _yaw_rotation(float(chi_u[self.yaw])) @ nominal.rotation

    def shifted(self, T_world_base: pin.SE3, local: int, step: float) -> pin.SE3:
        """The base pose ``T_world_base`` with this body's coordinate ``local`` moved by
        ``step`` (a translation along its axis, or a turn about the vertical through the
        base origin): ``pose_at(χ + step e_local)`` when ``T_world_base = pose_at(χ)``."""
        T = T_world_base.copy()
        if self.coordinates[local].is_rotation:
            T.rotation = _yaw_rotation(step) @ T_world_base.rotation
        else:
            T.translation = T_world_base.translation + step * self.directions[:, local]
        return T

    def jacobian_at(self, T_world_base: pin.SE3) -> FloatArray:
        """``Ju`` (6 × nu) of the frames on the body when its base is at ``T_world_base``."""
        Ju = self.Ju_world.copy()
        self._refresh_yaw_column(Ju, T_world_base)
        return Ju

    def _refresh_yaw_column(self, Ju: FloatArray, T_world_base: pin.SE3) -> None:
        if self.yaw is not None:
            Ju[:3, self.columns.start + self.yaw] = np.cross(T_world_base.translation, _E_Z)

    def true_from_estimate(self) -> pin.SE3:
        """``T_true · T_estimate⁻¹``: maps a pose of the estimated body to the true one."""
        return self.T_world_true * self.T_world_estimate.inverse()

    # --------------------------------------------------------------------------- estimate
    def apply_estimate(self, chi_u: FloatArray) -> None:
        """Place the estimated pose at ``chi_u`` (this body's entries), refresh ``Ju`` and
        move what follows the estimate (:meth:`_follow_estimate`)."""
        self._place(self.T_world_estimate, chi_u)
        self._refresh_yaw_column(self.Ju_world, self.T_world_estimate)
        self._follow_estimate()

    def _follow_estimate(self) -> None:
        """Move the frames on the body to ``T_world_estimate`` (subclasses)."""


class UncertainObject(UncertainBody):
    """An object with uncertainty coordinates; its frames follow the estimated pose.

    Args:
        obj: the object (its ``T_world_base`` is the nominal pose and stays so).
        coordinates: its uncertainty coordinates.
        frames: the object frames on ``obj``.
        columns: the entries of the scene's stacked ``χu`` that belong to this object.
        n_uncertain: size of the stacked ``χu``.
    """

    def __init__(
        self,
        obj: SceneObject,
        coordinates: Sequence[UncertaintyCoordinate],
        frames: Sequence[ObjectFrame],
        columns: slice,
        n_uncertain: int,
    ) -> None:
        self.obj = obj
        self.frames = list(frames)
        self._T_base_frames = [obj.segments[f.segment] * f.T_segment_frame for f in frames]
        super().__init__(obj.name, "object", obj.T_world_base, coordinates, columns, n_uncertain)

    def _follow_estimate(self) -> None:
        T = self.T_world_estimate
        for frame, T_base_frame in zip(self.frames, self._T_base_frames, strict=True):
            frame.T_world_frame = T * T_base_frame
