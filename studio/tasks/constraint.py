"""Constraint-controllers (CCs): output equations and their controllers.

A CC selects outputs ``y = Cf χf + Cq q`` (feature coordinates of its VKC and/or robot
joints), follows a trajectory ``yd(t), ẏd(t)`` and asks for the output velocity

    ẏ°d = ẏd + Kp (yd − y)            (angle errors wrapped to [−π, π), optionally clipped)

with effective weights ``Wy = Wy_global · Wy_local`` at its priority level. Differentiating
the output equation with ``χ̇f = H q̇`` from the VKC gives the CC's rows of the level matrix

    A = Cq + Cf H          (= Cq − Cf Jf⁻¹ Jq of the notes).

``Wy_global`` defaults to 0 (switched off), as in iTaSC 2.0; ``activate`` sets it to 1.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from studio.spatial import FloatArray, wrap_angle
from studio.tasks.trajectories import TrajectoryGenerator
from studio.tasks.vkc import VirtualKinematicChain


class HoldPosition(TrajectoryGenerator):
    """Holds the outputs where they were when the CC started (``ẏd = 0``)."""

    kind = "hold"

    def __init__(self, value: FloatArray) -> None:
        self._value = np.array(value, dtype=float)
        self._zero = np.zeros_like(self._value)

    @property
    def dimension(self) -> int:
        return int(self._value.shape[0])

    def sample(self, t: float) -> tuple[FloatArray, FloatArray]:
        return self._value, self._zero


class ConstraintController:
    """A constraint-controller on a VKC's feature coordinates and/or robot joints.

    Args:
        name: the CC's name (``CC_TraceLine``).
        priority: priority number; 1 is the highest.
        vkc: the VKC whose feature coordinates it constrains (None: joints only).
        outputs: output names: feature coordinates of ``vkc`` (``x``) or qualified joints
            (``Robot.panda_joint1``, or the bare joint name when unique).
        joint_names: qualified names of the scene's stacked joints.
        joint_angular: 1 for revolute scene joints, 0 for prismatic (for angle wrapping).
        kp: proportional gain(s) [1/s], scalar or one per output, ≥ 0.
        weights: ``Wy_local`` diagonal, scalar or one per output, ≥ 0.
        active: initial ``Wy_global`` (True = 1, False = 0 = off).
        trajectory: the trajectory generator (default: hold the outputs' initial values).
        max_error: optional clipping of ``yd − y`` per output before the gain (SI units).
    """

    def __init__(
        self,
        name: str,
        *,
        priority: int,
        vkc: VirtualKinematicChain | None,
        outputs: Sequence[str],
        joint_names: Sequence[str],
        joint_angular: FloatArray,
        kp: float | Sequence[float] = 1.0,
        weights: float | Sequence[float] = 1.0,
        active: bool = False,
        trajectory: TrajectoryGenerator | None = None,
        max_error: float | Sequence[float] | None = None,
    ) -> None:
        if not isinstance(priority, int) or priority < 1:
            raise ValueError(f"CC {name!r}: priority must be an integer ≥ 1, got {priority!r}")
        if not outputs:
            raise ValueError(f"CC {name!r}: give at least one output")
        if len(set(outputs)) != len(outputs):
            raise ValueError(f"CC {name!r}: duplicate outputs in {list(outputs)}")
        self.name = name
        self.priority = priority
        self.vkc = vkc
        self.output_names = list(outputs)
        m = len(outputs)
        n = len(joint_names)
        n_features = vkc.n_features if vkc is not None else 0
        self.Cf: FloatArray = np.zeros((m, n_features))
        self.Cq: FloatArray = np.zeros((m, n))
        angular = np.zeros(m)
        for row, output in enumerate(outputs):
            if vkc is not None and output in vkc.feature_names:
                column = vkc.feature_names.index(output)
                self.Cf[row, column] = 1.0
                angular[row] = vkc.angular[column]
                continue
            joint_column = _joint_index(output, joint_names)
            if joint_column is None:
                features = ""
                if vkc is not None:
                    features = f"feature coordinates: {', '.join(vkc.feature_names)}; "
                raise ValueError(
                    f"CC {name!r}: unknown output {output!r} ({features}joints: "
                    f"{', '.join(joint_names)})"
                )
            self.Cq[row, joint_column] = 1.0
            angular[row] = joint_angular[joint_column]
        self.angular = angular
        self.dimension = m
        self.kp = _per_output(name, "kp", kp, m)
        self.wy_local = _per_output(name, "weights", weights, m)
        self.wy_global = 1.0 if active else 0.0
        self.max_error = None if max_error is None else _per_output(name, "max_error", max_error, m)
        if trajectory is not None and trajectory.dimension != m:
            raise ValueError(
                f"CC {name!r}: trajectory {trajectory.kind!r} has {trajectory.dimension} "
                f"outputs but the CC has {m} ({', '.join(outputs)})"
            )
        self.trajectory: TrajectoryGenerator | None = trajectory
        self.trajectory_start_time = 0.0
        self.trajectory_running = trajectory is not None
        self._held: TrajectoryGenerator | None = None
        # state after update()
        self.y: FloatArray = np.zeros(m)
        self.yd: FloatArray = np.zeros(m)
        self.yd_dot: FloatArray = np.zeros(m)
        self.ydot_desired: FloatArray = np.zeros(m)
        self.error: FloatArray = np.zeros(m)
        self._has_angles = bool(angular.any())
        self._uses_features = vkc is not None and bool(self.Cf.any())
        self._uses_joints = bool(self.Cq.any())

    # ---------------------------------------------------------------------------- skills API
    @property
    def active(self) -> bool:
        """Whether the CC currently takes part (``Wy_global`` > 0)."""
        return self.wy_global > 0.0

    def activate(self, weight: float = 1.0) -> None:
        """Switch the CC on: ``Wy_global = weight`` (1 by default)."""
        self.wy_global = float(weight)

    def deactivate(self) -> None:
        """Switch the CC off: ``Wy_global = 0``."""
        self.wy_global = 0.0

    def start_trajectory(self, t: float, trajectory: TrajectoryGenerator | None = None) -> None:
        """(Re)start the trajectory generator at time ``t`` [s], optionally replacing it."""
        if trajectory is not None:
            if trajectory.dimension != self.dimension:
                raise ValueError(
                    f"CC {self.name!r}: trajectory has {trajectory.dimension} outputs, "
                    f"the CC has {self.dimension}"
                )
            self.trajectory = trajectory
        self.trajectory_start_time = t
        self.trajectory_running = self.trajectory is not None

    def stop_trajectory(self) -> None:
        """Stop the generator: the outputs' desired values are held where they are now."""
        self._held = HoldPosition(self.yd)
        self.trajectory_running = False

    def hold_current(self) -> None:
        """Desired values := current outputs (used when a CC starts without a trajectory)."""
        self._held = HoldPosition(self.y)
        self.trajectory_running = False

    # ------------------------------------------------------------------------- control tick
    def measure(self, q: FloatArray) -> FloatArray:
        """Outputs ``y = Cf χf + Cq q`` at the current state."""
        if self._uses_features and self.vkc is not None:
            y: FloatArray = self.Cf @ self.vkc.feature_coordinates
            if self._uses_joints:
                y += self.Cq @ q
            return y
        return np.asarray(self.Cq @ q, dtype=float)

    def update(self, t: float, q: FloatArray) -> None:
        """Outputs, desired values and the control law ``ẏ°d`` at time ``t`` [s]."""
        self.y = self.measure(q)
        if self.trajectory_running and self.trajectory is not None:
            self.yd, self.yd_dot = self.trajectory.sample(t - self.trajectory_start_time)
        else:
            if self._held is None:
                self._held = HoldPosition(self.y)
            self.yd, self.yd_dot = self._held.sample(0.0)
        error = self.yd - self.y
        if self._has_angles and np.abs(error).max() > math.pi:
            error = error + self.angular * (wrap_angle(error) - error)
        self.error = error
        if self.max_error is not None:
            error = np.clip(error, -self.max_error, self.max_error)
        self.ydot_desired = self.yd_dot + self.kp * error

    def write_jacobian(self, out: FloatArray) -> None:
        """Write the CC's rows ``A = Cq + Cf H`` into ``out`` (m × n)."""
        if self._uses_features and self.vkc is not None:
            np.matmul(self.Cf, self.vkc.H, out=out)
            if self._uses_joints:
                out += self.Cq
        else:
            out[:] = self.Cq

    @property
    def weights(self) -> FloatArray:
        """Effective output weights ``Wy = Wy_global · Wy_local`` (m,)."""
        return self.wy_global * self.wy_local


def _joint_index(output: str, joint_names: Sequence[str]) -> int | None:
    if output in joint_names:
        return list(joint_names).index(output)
    matches = [i for i, name in enumerate(joint_names) if name.split(".", 1)[-1] == output]
    return matches[0] if len(matches) == 1 else None


def _per_output(cc: str, what: str, value: float | Sequence[float], m: int) -> FloatArray:
    array = np.atleast_1d(np.asarray(value, dtype=float))
    if array.shape == (1,):
        array = np.full(m, float(array[0]))
    if array.shape != (m,):
        raise ValueError(f"CC {cc!r}: {what} needs 1 or {m} values, got {array.shape[0]}")
    if not np.all(np.isfinite(array)) or np.any(array < 0):
        raise ValueError(f"CC {cc!r}: {what} must be finite and ≥ 0, got {array.tolist()}")
    return array
