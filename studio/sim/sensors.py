"""Simulated sensors: a laser distance sensor whose reading is a ray cast (trimesh) against
the TRUE geometry of the scene.

:class:`TrueGeometry` holds one mesh per object in the object's base frame (cylinders with
fine facets: 512 sides, a radial error below 3 µm for r = 0.15 m) with its ray intersector
(trimesh's embree backend when installed, else the pure-Python triangle intersector); a
ray is cast in each object's base frame at the object's true pose, so objects whose truth
moves need no mesh rebuild. :class:`LaserDistanceSensor` casts its beam along its frame's
+z axis at a given rate, adds Gaussian noise (seeded RNG) and drops readings with a given
probability. A beam that hits nothing within ``max_range`` gives no measurement (a miss).
A sensor on a body whose pose is uncertain (a robot base) casts from where it truly is:
its ``true_correction`` gives ``T_true · T_estimate⁻¹`` of that body's base, applied to the
frame's (estimated) pose (docs/estimation.md).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import pinocchio as pin

from studio.scene.frames import ObjectFrame
from studio.scene.objects import SceneObject
from studio.spatial import FloatArray

#: sides of the cylinders of the true geometry
TRUE_CYLINDER_SECTIONS = 512

ReadingStatus = Literal["ok", "dropout", "miss", "idle"]


def ray_backend() -> str:
    """``embree`` or ``triangle`` (trimesh's pure-Python/numpy intersector)."""
    import trimesh.ray

    return "embree" if trimesh.ray.has_embree else "triangle"


class TrueGeometry:
    """The scene's objects at their true poses, for ray casts.

    Args:
        objects: the scene's objects.
        true_pose: object name → its true ``T_world_base`` right now (called per cast);
            objects it returns None for sit at their ``T_world_base``.
    """

    def __init__(
        self,
        objects: Mapping[str, SceneObject],
        true_pose: Callable[[str], pin.SE3 | None] | None = None,
    ) -> None:
        self._items: list[tuple[SceneObject, Any]] = []
        for obj in objects.values():
            if not obj.shapes:
                continue
            mesh = obj.base_trimesh(TRUE_CYLINDER_SECTIONS)
            self._items.append((obj, mesh.ray))
        self._true_pose = true_pose

    def cast(self, origin: FloatArray, direction: FloatArray) -> tuple[float, str] | None:
        """Distance to the first true surface along the ray, and the object hit (or None)."""
        best: tuple[float, str] | None = None
        for obj, intersector in self._items:
            T = self._true_pose(obj.name) if self._true_pose is not None else None
            if T is None:
                T = obj.T_world_base
            R = T.rotation
            o = R.T @ (origin - T.translation)
            d = R.T @ direction
            locations, _rays, _triangles = intersector.intersects_location(
                o.reshape(1, 3), d.reshape(1, 3), multiple_hits=False
            )
            if len(locations) == 0:
                continue
            distance = float(np.linalg.norm(locations[0] - o))
            if best is None or distance < best[0]:
                best = (distance, obj.name)
        return best


@dataclass
class SensorReading:
    """One reading: ``status`` ``ok`` (``value`` [m]), ``dropout``, ``miss`` or ``idle``."""

    status: ReadingStatus
    value: float = 0.0
    true_value: float = 0.0
    body: str = ""


class LaserDistanceSensor:
    """A laser distance sensor on an object frame (beam along the frame's +z).

    Args:
        name: the sensor's name.
        frame: the laser's object frame.
        sigma: standard deviation of the Gaussian noise [m].
        rate_hz: readings per second (at most one per control tick).
        dropout: probability that a due reading is lost.
        max_range: a beam longer than this hits nothing [m].
        seed: of the sensor's random generator (noise and dropouts).
    """

    def __init__(
        self,
        name: str,
        frame: ObjectFrame,
        *,
        sigma: float = 0.001,
        rate_hz: float = 100.0,
        dropout: float = 0.0,
        max_range: float = 2.0,
        seed: int = 0,
    ) -> None:
        if not (math.isfinite(sigma) and sigma >= 0):
            raise ValueError(f"sensor {name!r}: sigma must be ≥ 0, got {sigma}")
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"sensor {name!r}: rate_hz must be > 0, got {rate_hz}")
        if not (0.0 <= dropout < 1.0):
            raise ValueError(f"sensor {name!r}: dropout must be in [0, 1), got {dropout}")
        if not (max_range > 0):
            raise ValueError(f"sensor {name!r}: max_range must be > 0, got {max_range}")
        self.name = name
        self.frame = frame
        self.sigma = float(sigma)
        self.rate_hz = float(rate_hz)
        self.period = 1.0 / self.rate_hz
        self.dropout = float(dropout)
        self.max_range = float(max_range)
        self.seed = seed
        self._rng = np.random.default_rng(seed)
        self._next_time = 0.0
        self.counts = {"due": 0, "ok": 0, "dropout": 0, "miss": 0}
        #: ``T_true · T_estimate⁻¹`` of the body carrying the frame, when that body's pose
        #: is estimated (a robot base or object with uncertainty coordinates); None: the
        #: frame's pose is the true one
        self.true_correction: Callable[[], pin.SE3] | None = None

    def beam(self) -> tuple[FloatArray, FloatArray]:
        """Origin and unit direction (+z) of the beam in the world, at the frame's pose."""
        T = self.frame.T_world_frame
        return np.array(T.translation), np.array(T.rotation[:, 2])

    def true_beam(self) -> tuple[FloatArray, FloatArray]:
        """Origin and direction of the beam where the sensor truly is (simulation)."""
        origin, direction = self.beam()
        if self.true_correction is not None:
            correction = self.true_correction()
            origin = correction.act(origin)
            direction = correction.rotation @ direction
        return origin, direction

    def due(self, t: float) -> bool:
        """Whether a reading is due at time ``t`` (advances the sensor's clock)."""
        if t + 1e-9 < self._next_time:
            return False
        self._next_time += self.period
        if self._next_time <= t:
            self._next_time = t + self.period
        return True

    def read(self, t: float, geometry: TrueGeometry) -> SensorReading:
        """The reading at time ``t`` (``idle`` when none is due)."""
        if not self.due(t):
            return SensorReading("idle")
        self.counts["due"] += 1
        # draw both random numbers always, so that dropouts do not shift the noise sequence
        noise = float(self._rng.standard_normal()) * self.sigma
        lost = float(self._rng.random()) < self.dropout
        if lost:
            self.counts["dropout"] += 1
            return SensorReading("dropout")
        origin, direction = self.true_beam()
        hit = geometry.cast(origin, direction)
        if hit is None or hit[0] > self.max_range:
            self.counts["miss"] += 1
            return SensorReading("miss")
        self.counts["ok"] += 1
        return SensorReading("ok", hit[0] + noise, hit[0], hit[1])
