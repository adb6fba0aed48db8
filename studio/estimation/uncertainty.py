"""Uncertainty coordinates ``χu``: virtual translation joints between an object's nominal
base and its estimated (or true) base.

An uncertain object carries named coordinates, each a translation along a world axis
(``x``, ``y``, ``z``) of its base: ``T_world_base(χu) = Trans(Σ_k χu_k a_k) · T_world_nominal``.
The object's own ``T_world_base`` (the project's nominal pose) is never changed: the
estimated pose ``T_world_estimate`` lives beside it, and the object frames on the object
follow the estimate (the tasks act relative to what is believed). The simulation's truth
``T_world_true`` (nominal + the project's ``truth`` offsets) is used only by simulated
sensors and reports.

``Ju`` of a frame on the object (pinocchio ``WORLD`` convention, ``[v; ω]`` with ``v`` the
velocity of the body point at the world origin): a translation along ``a_k`` moves every
point of the object by ``a_k``, so column ``k`` is ``[a_k; 0]``, the same for every frame on
the object and constant (the coordinates are translations).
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


@dataclass(frozen=True)
class UncertaintyCoordinate:
    """One uncertainty coordinate of an object: a translation of its base along a world axis.

    Attributes:
        name: the coordinate's name on its object (``x``); reported as ``Object.name``.
        axis: ``x``, ``y`` or ``z`` (world axes).
        initial: the initial estimate [m] (offset from the nominal pose).
        sigma: the initial standard deviation [m].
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
        if self.axis not in UNCERTAINTY_AXES:
            raise ValueError(
                f"uncertainty coordinate {self.name!r}: axis must be x, y or z, got {self.axis!r}"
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
    def direction(self) -> FloatArray:
        return np.array(UNCERTAINTY_AXES[self.axis])

    @property
    def true_offset(self) -> float:
        return self.initial if self.truth is None else self.truth

    @property
    def state_size(self) -> int:
        """Entries of the filter state: 1 (position) or 2 (position, velocity)."""
        return 2 if self.process == "constant_velocity" else 1


class UncertainObject:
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
        names = [c.name for c in coordinates]
        if not names:
            raise ValueError(f"object {obj.name!r}: uncertainty needs at least one coordinate")
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise ValueError(f"object {obj.name!r}: duplicate uncertainty coordinate {duplicates}")
        self.obj = obj
        self.name = obj.name
        self.coordinates = list(coordinates)
        self.frames = list(frames)
        self.columns = columns
        #: the nominal pose (a copy: the project's value)
        self.T_world_nominal: pin.SE3 = obj.T_world_base.copy()
        self.T_world_estimate: pin.SE3 = obj.T_world_base.copy()
        self.T_world_true: pin.SE3 = obj.T_world_base.copy()
        #: 3 × k: the world directions of this object's coordinates
        self.directions: FloatArray = np.array([c.direction for c in coordinates]).T
        self._T_base_frames = [obj.segments[f.segment] * f.T_segment_frame for f in frames]
        #: ``Ju`` (6 × nu) of every frame on this object (world convention), constant
        self.Ju_world: FloatArray = np.zeros((6, n_uncertain))
        self.Ju_world[:3, columns] = self.directions
        self._true_offsets = np.array([c.true_offset for c in coordinates])
        self._true_velocities = np.array([c.truth_velocity for c in coordinates])
        self.set_truth_time(0.0)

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
        """``T_world_base`` at this object's coordinates ``chi_u`` (k,)."""
        T = self.T_world_nominal.copy()
        T.translation = self.T_world_nominal.translation + self.directions @ chi_u
        return T

    def apply_estimate(self, chi_u: FloatArray) -> None:
        """Place the estimated pose at ``chi_u`` (this object's entries) and its frames."""
        T = self.T_world_estimate
        T.translation = self.T_world_nominal.translation + self.directions @ chi_u
        for frame, T_base_frame in zip(self.frames, self._T_base_frames, strict=True):
            frame.T_world_frame = T * T_base_frame
