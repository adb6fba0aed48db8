"""Constraint-controllers (CCs): output equations and their controllers.

A CC selects outputs ``y = Cf χf + Cq q`` (feature coordinates of its VKC and/or robot
joints), follows a trajectory ``yd(t), ẏd(t)`` and asks for the output velocity

    ẏ°d = ẏd + Kp (yd − y)            (angle errors wrapped to [−π, π), optionally clipped)

with effective weights ``Wy = Wy_global · Wy_local`` at its priority level. Differentiating
the output equation with ``χ̇f = H q̇`` from the VKC gives the CC's rows of the level matrix

    A = Cq + Cf H          (= Cq − Cf Jf⁻¹ Jq of the notes).

``Wy_global`` defaults to 0 (switched off), as in iTaSC 2.0; ``activate`` sets it to 1.

An output is either an *equality* (it tracks ``yd``) or a *range* ``ymin ≤ y ≤ ymax`` (one
side may be ±inf). A range output becomes the inequality row

    K (ymin − y) ≤ ẏ ≤ K (ymax − y)        (K = the output's ``kp``)

of the level (``ydot_min``/``ydot_max``), which the QP solvers enforce; inside the range it
asks nothing. Its ``yd`` is the nearest point of the range, ``clip(y, ymin, ymax)``, so its
``error`` is the distance outside the range (0 inside) and its ``ẏ°d`` is the equality
``K (clip(y, ymin, ymax) − y) = clip(0, ẏmin, ẏmax)`` (0 inside, back into the range from
outside) for a solver that would treat every row as an equality. (WDLS does not use it: it
switches a range row off inside its range and makes it the equality toward the nearest
bound outside.)
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from studio.scene.scene import joint_column
from studio.spatial import FloatArray, wrap_angle
from studio.tasks.cc_ranges import OutputRanges, Ranges
from studio.tasks.cc_rows import gather_rows
from studio.tasks.control_laws import ControlLaw, tracking_rates
from studio.tasks.trajectories import Setpoint, TrajectoryGenerator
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
        max_error: optional clipping of ``yd − y`` per output before the gain (SI units);
            for a range output it bounds the distance to the range the bounds may ask for.
        ranges: range outputs ``{output: (ymin, ymax)}`` (``None`` or ±inf: that side is
            open); the other outputs are equalities. A range output needs ``kp`` > 0.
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
        ranges: Ranges | None = None,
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
            joint_column_index = joint_column(output, joint_names)
            if joint_column_index is None:
                features = ""
                if vkc is not None:
                    features = f"feature coordinates: {', '.join(vkc.feature_names)}; "
                raise ValueError(
                    f"CC {name!r}: unknown output {output!r} ({features}joints: "
                    f"{', '.join(joint_names)})"
                )
            self.Cq[row, joint_column_index] = 1.0
            angular[row] = joint_angular[joint_column_index]
        self.angular = angular
        self.dimension = m
        self.kp = per_output(name, "kp", kp, self.output_names)
        self.wy_local = per_output(name, "weights", weights, self.output_names)
        self.wy_global = 1.0 if active else 0.0
        self.max_error = (
            None if max_error is None else per_output(name, "max_error", max_error, outputs)
        )
        if trajectory is not None and trajectory.dimension != m:
            raise ValueError(
                f"CC {name!r}: trajectory {trajectory.kind!r} has {trajectory.dimension} "
                f"outputs but the CC has {m} ({', '.join(outputs)})"
            )
        self.trajectory: TrajectoryGenerator | None = trajectory
        #: another control law than ``ẏd + Kp e`` (:mod:`studio.tasks.control_laws`), or None
        self.control_law: ControlLaw | None = None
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
        self._feature_index, self._joint_index = self._output_columns()
        self._set_ranges(ranges or {})

    def _output_columns(self) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """The column of ``χf`` and of ``q`` each output selects: ``y = χf[i]`` (or
        ``q[i]``) is ``Cf χf + Cq q`` exactly, as every row of ``Cf | Cq`` holds a single 1;
        rows of ``H`` likewise give ``Cf H`` (used when all outputs are of one kind)."""
        empty = np.zeros(0, dtype=np.intp)
        features = np.argmax(self.Cf, axis=1) if self.Cf.shape[1] else empty
        joints = np.argmax(self.Cq, axis=1) if self.Cq.shape[1] else empty
        return features, joints

    def _set_ranges(self, ranges: Ranges) -> None:
        """Validate the range outputs (:class:`~studio.tasks.cc_ranges.OutputRanges`)."""
        m = self.dimension
        self.output_ranges = OutputRanges(self.name, self.output_names, self.kp, self.angular,
                                          ranges)
        #: ``equality`` or ``range`` per output; the bounds; which outputs are ranges (m,)
        self.kinds: list[str] = self.output_ranges.kinds
        self.ymin: FloatArray = self.output_ranges.ymin
        self.ymax: FloatArray = self.output_ranges.ymax
        self.is_range = self.output_ranges.is_range
        self.has_ranges = self.output_ranges.any
        #: Velocity bounds ``K (ymin − y)``, ``K (ymax − y)`` after update() (−inf/+inf on
        #: equality outputs and open sides).
        self.ydot_min: FloatArray = np.full(m, -np.inf)
        self.ydot_max: FloatArray = np.full(m, np.inf)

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

    @property
    def held_trajectory(self) -> TrajectoryGenerator | None:
        """What holds the desired values while no trajectory runs (None: not yet fixed)."""
        return self._held

    def set_gains(self, kp: float | Sequence[float]) -> None:
        """Set ``Kp`` [1/s]: one value for every output or one per output (:func:`per_output`)."""
        self.kp = per_output(self.name, "kp", kp, self.output_names)

    def set_weights(self, weights: float | Sequence[float]) -> None:
        """Set ``Wy_local``: one value for every output or one per output."""
        self.wy_local = per_output(self.name, "weights", weights, self.output_names)

    def set_setpoint(self, t: float, value: Sequence[float]) -> None:
        """Replace the trajectory by the constant ``value`` (one per output) from time ``t``."""
        self.start_trajectory(t, Setpoint(list(value)))

    def continue_from(
        self, previous: ConstraintController, *, trajectory: bool, tuning: bool = False
    ) -> None:
        """Take over the run state of ``previous`` (this CC's former self before an edit):
        always its activation ``Wy_global``; when both have the same number of outputs,
        with ``trajectory`` its trajectory generator as it runs (the generator, its clock
        ``t0`` [s] so that ``yd(t − t0)`` goes on, whether it runs, the held ``yd`` of a
        stopped one) and with ``tuning`` its ``Kp`` [1/s] and ``Wy_local`` (values a skill
        or the user set while it ran)."""
        self.wy_global = previous.wy_global
        if previous.dimension != self.dimension:
            return
        if tuning:
            self.kp = previous.kp.copy()
            self.wy_local = previous.wy_local.copy()
        if not trajectory:
            return
        self.trajectory = previous.trajectory
        self.trajectory_start_time = previous.trajectory_start_time
        self.trajectory_running = previous.trajectory_running
        self._held = previous.held_trajectory
        self.yd = previous.yd.copy()
        self.yd_dot = previous.yd_dot.copy()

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
        """Outputs ``y = Cf χf + Cq q`` at the current state (a new array)."""
        if self._uses_features and self.vkc is not None:
            if not self._uses_joints:  # y = χf[index]: the same values as Cf χf
                y: FloatArray = self.vkc.feature_coordinates.take(self._feature_index)
                return y
            y = self.Cf @ self.vkc.feature_coordinates
            y += self.Cq @ q
            return y
        if self._uses_joints:
            joints: FloatArray = q.take(self._joint_index)
            return joints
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
        if self.has_ranges:
            self._update_ranges()
        if self.max_error is None and self.control_law is None:
            y = self.y
            rates = np.empty((2, y.shape[0]))  # new arrays each tick: e, ẏ°d
            try:  # the default law in one call (the same operations as below)
                done = tracking_rates(y, self.yd, self.yd_dot, self.kp, self._has_angles,
                                      rates)
            except TypeError:  # another dtype or layout: the NumPy expressions below
                done = False
            if done:  # (else declined, e.g. angles to wrap)
                self.error = rates[0]
                self.ydot_desired = rates[1]
                return
        self._apply_law(t)

    def _apply_law(self, t: float) -> None:
        """``e = yd − y`` (angles wrapped), clipped by ``max_error``, and ``ẏ°d``."""
        error = self.yd - self.y
        if self._has_angles and max(map(abs, error.tolist())) > math.pi:  # (no NumPy reduction)
            error = error + self.angular * (wrap_angle(error) - error)
        self.error = error
        max_error = self.max_error
        if max_error is not None:  # = np.clip(error, −max_error, max_error), a third of it
            error = np.minimum(np.maximum(error, -max_error), max_error)
        if self.control_law is None:
            self.ydot_desired = self.yd_dot + self.kp * error
        else:
            self.ydot_desired = self.control_law.ydot_desired(
                t, self.y, self.yd_dot, error, self.kp
            )

    def _update_ranges(self) -> None:
        """Range outputs: ``yd = clip(y, ymin, ymax)``, ``ẏd = 0`` and the velocity bounds."""
        self.yd, self.yd_dot, self.ydot_min, self.ydot_max = self.output_ranges.rates(
            self.y, self.yd, self.yd_dot, self.kp, self.max_error)

    def write_jacobian(self, out: FloatArray) -> None:
        """Write the CC's rows ``A = Cq + Cf H`` into ``out`` (m × n)."""
        if self._uses_features and self.vkc is not None:
            if not self._uses_joints:  # rows of H: the same values as Cf H
                self.vkc.H.take(self._feature_index, axis=0, out=out, mode="clip")
                return
            np.matmul(self.Cf, self.vkc.H, out=out)
            if self._uses_joints:
                out += self.Cq
        else:
            out[...] = self.Cq

    def write_level_rows(self, A: FloatArray, ydot: FloatArray, wy: FloatArray) -> None:
        """Write the CC's rows of its level: ``A = Cq + Cf H`` (:meth:`write_jacobian`),
        ``ẏ°d`` and ``Wy = Wy_local · Wy_global`` into ``A`` (m × n), ``ydot``, ``wy`` (m,);
        for outputs that are feature coordinates only, in one call (:mod:`.cc_rows`)."""
        vkc = self.vkc
        if self._uses_features and vkc is not None and not self._uses_joints:
            try:
                if gather_rows(vkc.H, self._feature_index, self.ydot_desired, self.wy_local,
                               self.wy_global, A, ydot, wy):
                    return
            except TypeError:  # another dtype: the NumPy operations below
                pass
        self.write_jacobian(A)
        ydot[...] = self.ydot_desired  # ([...] =: the fast path of a copy)
        np.multiply(self.wy_local, self.wy_global, out=wy)

    @property
    def output_units(self) -> list[str]:
        """The SI unit of each output: ``rad`` (an angle) or ``m`` (a length)."""
        return ["rad" if flag > 0 else "m" for flag in self.angular]

    @property
    def weights(self) -> FloatArray:
        """Effective output weights ``Wy = Wy_global · Wy_local`` (m,)."""
        return self.wy_global * self.wy_local



def per_output(
    cc: str, what: str, value: float | Sequence[float], outputs: Sequence[str]
) -> FloatArray:
    """The one per-output broadcast rule: ``value`` is one number (for every output) or one
    per output, each finite and ≥ 0; returns the (m,) array.

    Raises:
        ValueError: wrong count, a non-finite or a negative value (the message names the
            CC, the parameter and its outputs).
    """
    m = len(outputs)
    array = np.atleast_1d(np.asarray(value, dtype=float))
    if array.shape == (1,):
        array = np.full(m, float(array[0]))
    if array.shape != (m,) or not np.all(np.isfinite(array)) or np.any(array < 0):
        shown = np.atleast_1d(np.asarray(value, dtype=float)).tolist()
        raise ValueError(
            f"CC {cc!r}: {what} must be finite and ≥ 0: give 1 or {m} finite values ≥ 0 "
            f"(outputs {', '.join(outputs)}), got {shown}"
        )
    return array
