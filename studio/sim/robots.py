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
    q: Any, qdot_command: Any, dt: float, lower: Any, upper: Any, velocity_limit: Any,
    velocity_saturations: Any, position_saturations: Any, q_next: Any, qdot: Any,
) -> None:  # pragma: no cover - compiled (tested through SimulatedRobots.step)
    """One tick of the module docstring's rule: ``q_next`` and ``qdot`` (n,) written,
    the saturation counters (int64, n) incremented in place."""
    n = q.shape[0]
    for i in range(n):
        value = qdot_command[i]
        limit = velocity_limit[i]
        if abs(value) > limit:
            velocity_saturations[i] += 1
            value = min(max(value, -limit), limit)
        qdot[i] = value
        q_next[i] = q[i] + dt * value
    outside = False
    for i in range(n):
        if q_next[i] < lower[i] or q_next[i] > upper[i]:
            position_saturations[i] += 1
            outside = True
    if outside:
        for i in range(n):
            q_next[i] = min(max(q_next[i], lower[i]), upper[i])
            qdot[i] = (q_next[i] - q[i]) / dt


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
        self.lower = np.ascontiguousarray(lower, dtype=float)
        self.upper = np.ascontiguousarray(upper, dtype=float)
        self.velocity_limit = np.ascontiguousarray(velocity_limit, dtype=float)
        self.q = np.clip(np.asarray(q0, dtype=float), self.lower, self.upper)
        self.qdot = np.zeros_like(self.q)
        self.velocity_saturations: NDArray[np.int64] = np.zeros(self.q.shape, dtype=np.int64)
        self.position_saturations: NDArray[np.int64] = np.zeros(self.q.shape, dtype=np.int64)
        # compile (or load) the kernel now, on a scratch copy: never in a control tick
        scratch = np.zeros_like(self.velocity_saturations)
        saturate_and_integrate(self.q, self.qdot, 1.0, self.lower, self.upper,
                               self.velocity_limit, scratch, scratch.copy(),
                               np.empty_like(self.q), np.empty_like(self.q))

    def step(self, qdot_command: FloatArray, dt: float) -> FloatArray:
        """Apply ``q̇d`` for ``dt`` [s]; returns the joint velocity actually applied.

        ``q`` and ``q̇`` are new arrays each tick (a caller may keep the previous ones)."""
        q: FloatArray = self.q
        q_next: FloatArray = np.empty_like(q)
        applied: FloatArray = np.empty_like(q)
        command = qdot_command
        if command.dtype != np.float64 or not command.flags.c_contiguous:
            command = np.ascontiguousarray(command, dtype=float)
        saturate_and_integrate(q, command, float(dt), self.lower, self.upper,
                               self.velocity_limit, self.velocity_saturations,
                               self.position_saturations, q_next, applied)
        self.q = q_next
        self.qdot = applied
        return applied

    @property
    def total_saturations(self) -> int:
        """Velocity plus position saturations of all joints so far."""
        return int(self.velocity_saturations.sum() + self.position_saturations.sum())
