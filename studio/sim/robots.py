"""Velocity-resolved simulation of the scene's robots.

The robots take the solver's joint velocities ``q̇d`` as commands: each tick the command is
saturated at the URDF's velocity limits and integrated at the tick period, and the result is
kept inside the position limits. Every saturation is counted, per joint.

Per joint ``i`` and tick of ``Δt`` [s]: ``q̇ᵢ = clip(q̇dᵢ, −vᵢ, vᵢ)`` (counted when
``|q̇dᵢ| > vᵢ``), ``qᵢ⁺ = qᵢ + Δt q̇ᵢ``; when any ``qᵢ⁺`` leaves ``[lowerᵢ, upperᵢ]`` (counted
per joint), every ``qᵢ⁺`` is clipped into its range and the applied velocity is read back
as ``q̇ᵢ = (qᵢ⁺ − qᵢ) / Δt``. The tick runs this as one compiled loop
(:func:`saturate_and_integrate`, numba: the same IEEE operations in the same order as the
NumPy expressions above, so the same bits); it is compiled (or loaded from numba's cache)
when the first :class:`SimulatedRobots` is made, never in a control tick.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from studio.spatial import FloatArray


@numba.njit(cache=True)
def saturate_and_integrate(
    q: Any, qdot_command: Any, dt: float, limits: Any, saturations: Any, out: Any,
) -> None:  # pragma: no cover - compiled (tested through SimulatedRobots.step)
    """One tick of the module docstring's rule. ``limits`` (3 × n): the rows ``lower``,
    ``upper``, ``velocity_limit``; ``saturations`` (2 × n, int64): the velocity and the
    position counters, incremented in place; ``out`` (2 × n): ``q_next`` and ``qdot``
    written. (Few arguments: numba's dispatch checks each one, every tick.)"""
    n = q.shape[0]
    for i in range(n):
        value = qdot_command[i]
        limit = limits[2, i]
        if abs(value) > limit:
            saturations[0, i] += 1
            value = min(max(value, -limit), limit)
        out[1, i] = value
        out[0, i] = q[i] + dt * value
    outside = False
    for i in range(n):
        if out[0, i] < limits[0, i] or out[0, i] > limits[1, i]:
            saturations[1, i] += 1
            outside = True
    if outside:
        for i in range(n):
            out[0, i] = min(max(out[0, i], limits[0, i]), limits[1, i])
            out[1, i] = (out[0, i] - q[i]) / dt


class SimulatedRobots:
    """All robots of a scene as one stacked, velocity-controlled joint vector.

    Args:
        q0: initial joint positions (n,) [rad or m].
        lower, upper: joint position limits (n,).
        velocity_limit: joint velocity limits (n,) [rad/s or m/s].
    """

    def __init__(
        self, q0: FloatArray, lower: FloatArray, upper: FloatArray, velocity_limit: FloatArray
    ) -> None:
        #: the rows lower, upper, velocity_limit, as the kernel takes them
        self._limits = np.array([lower, upper, velocity_limit], dtype=float)
        self.lower, self.upper, self.velocity_limit = self._limits
        self.q = np.clip(np.asarray(q0, dtype=float), self.lower, self.upper)
        self.qdot = np.zeros_like(self.q)
        #: the rows velocity_saturations, position_saturations, as the kernel takes them
        self._shape = (2, self.q.shape[0])
        self._saturations = np.zeros(self._shape, dtype=np.int64)
        self.velocity_saturations: NDArray[np.int64] = self._saturations[0]
        self.position_saturations: NDArray[np.int64] = self._saturations[1]
        # compile (or load) the kernel now, on a scratch copy: never in a control tick
        saturate_and_integrate(self.q, self.qdot, 1.0, self._limits,
                               np.zeros_like(self._saturations), np.empty(self._shape))

    def step(self, qdot_command: FloatArray, dt: float) -> FloatArray:
        """Apply ``q̇d`` for ``dt`` [s]; returns the joint velocity actually applied.

        ``q`` and ``q̇`` are new arrays each tick (the two rows of one new array; a caller
        may keep the previous ones)."""
        command = qdot_command
        if command.dtype != np.float64 or not command.flags.c_contiguous:
            command = np.ascontiguousarray(command, dtype=float)
        out: FloatArray = np.empty(self._shape)
        saturate_and_integrate(self.q, command, float(dt), self._limits, self._saturations, out)
        applied: FloatArray = out[1]
        self.q = out[0]
        self.qdot = applied
        return applied

    @property
    def total_saturations(self) -> int:
        """Velocity plus position saturations of all joints so far."""
        return int(self.velocity_saturations.sum() + self.position_saturations.sum())
