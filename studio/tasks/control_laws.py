"""Control laws of a constraint-controller beyond P + feed-forward.

A CC asks for the output velocity ``ẏ°d``. Its default law (in
:mod:`studio.tasks.constraint`) is proportional with feed-forward, ``ẏ°d = ẏd + Kp e`` with
``e = yd − y``. :class:`PDOnOutput` adds a derivative term:

    ẏ°d = ẏd + Kp e + Kd ė,        ė = ẏd − v

where ``v`` is the output's rate ``ẏ`` seen through a first-order low-pass filter of time
constant ``τ`` (``τ v̇ + v = ẏ``): the derivative acts on the measured output, not on the
error, so a step of the setpoint gives no derivative kick. ``Kd`` is dimensionless
(velocity per velocity) and ``τ`` [s] > 0. Discretised per tick (``Δt`` between two
updates) by backward Euler: ``v_k = α v_{k−1} + (1 − α)(y_k − y_{k−1})/Δt``,
``α = τ / (τ + Δt)``; the first update has no previous output and takes ``v = 0``.

With a robot that realises ``ẏ = ẏ°d`` (a velocity-resolved output) and a constant
setpoint, the state ``(e, v)`` obeys

    ė = −Kp e + Kd v,        τ v̇ = Kp e − (1 + Kd) v

a second-order system with ``s² + (Kp + (1 + Kd)/τ) s + Kp/τ = 0``: ``ωn = √(Kp/τ)`` and
``ζ = (Kp τ + 1 + Kd) / (2 √(Kp τ)) ≥ 1`` (never oscillating: on a velocity-resolved output
the derivative term damps). ``Kd = 0`` is the P law again, whatever ``τ``.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from typing import Any

import numba
import numpy as np

from studio.spatial import FloatArray

__all__ = [
    "CONTROL_LAWS", "ControlLaw", "PDOnOutput", "control_law_from_spec", "tracking_rates",
]


@numba.njit(
    "boolean(float64[::1], float64[::1], float64[::1], float64[::1], boolean, float64[:, ::1])",
    cache=True,
)
def tracking_rates(
    y: FloatArray, yd: FloatArray, yd_dot: FloatArray, kp: FloatArray, check_angles: bool,
    out: FloatArray,
) -> bool:  # pragma: no cover - compiled (tested against the NumPy expressions)
    """The default law in one call: ``out[0] = e = yd − y`` and ``out[1] = ẏ°d = ẏd + Kp e``
    (``out`` 2 × m), the IEEE operations of the NumPy expressions in their order (numba
    contracts no multiply-add); True. False (declined: the caller runs the NumPy
    expressions) for no outputs, sizes that disagree, or, with ``check_angles``,
    ``max |e| > π`` (the largest as Python's ``max`` finds it, NaN included): angles to
    wrap. Arrays of another dtype or layout than the signature's raise TypeError."""
    m = y.shape[0]
    if (m == 0 or yd.shape[0] != m or yd_dot.shape[0] != m or kp.shape[0] != m
            or out.shape[0] != 2 or out.shape[1] != m):
        return False
    for i in range(m):
        out[0, i] = yd[i] - y[i]
    if check_angles:
        largest = abs(out[0, 0])
        for i in range(1, m):
            value = abs(out[0, i])
            if value > largest:
                largest = value
        if largest > math.pi:
            return False
    for i in range(m):
        out[1, i] = yd_dot[i] + kp[i] * out[0, i]
    return True


class ControlLaw(ABC):
    """Turns a CC's state into its desired output velocity ``ẏ°d`` (m,)."""

    #: Name used in project files (``pd``).
    kind: str = ""

    @abstractmethod
    def ydot_desired(
        self, t: float, y: FloatArray, yd_dot: FloatArray, error: FloatArray, kp: FloatArray
    ) -> FloatArray:
        """``ẏ°d`` [output units/s] at time ``t`` [s] from the outputs ``y``, the desired
        rates ``ẏd``, the (wrapped, clipped) errors ``e`` and the gains ``Kp`` [1/s]."""

    @abstractmethod
    def reset(self) -> None:
        """Forget the past (the next update starts the filter afresh)."""


class PDOnOutput(ControlLaw):
    """``ẏ°d = ẏd + Kp e + Kd (ẏd − v)`` with ``v`` the low-pass filtered output rate.

    Args:
        dimension: the CC's number of outputs m.
        kd: derivative gain(s) [-], one or one per output, ≥ 0.
        filter_time: ``τ`` [s] of the derivative's low-pass filter, > 0.
    """

    kind = "pd"

    def __init__(
        self, dimension: int, kd: float | Sequence[float], filter_time: float = 0.01
    ) -> None:
        gains = np.atleast_1d(np.asarray(kd, dtype=float))
        if gains.shape == (1,):
            gains = np.full(dimension, float(gains[0]))
        if gains.shape != (dimension,):
            raise ValueError(f"kd needs 1 or {dimension} values, got {gains.shape[0]}")
        if not (np.all(np.isfinite(gains)) and np.all(gains >= 0.0)):
            raise ValueError(f"kd must be finite and ≥ 0, got {gains.tolist()}")
        if not (math.isfinite(filter_time) and filter_time > 0.0):
            raise ValueError(f"filter_time must be finite and > 0 s, got {filter_time}")
        self.kd: FloatArray = gains
        self.filter_time = float(filter_time)
        self.rate: FloatArray = np.zeros(dimension)  # v, the filtered output rate
        self._previous_y: FloatArray = np.zeros(dimension)
        self._previous_t: float | None = None

    def reset(self) -> None:
        self.rate[:] = 0.0
        self._previous_t = None

    def ydot_desired(
        self, t: float, y: FloatArray, yd_dot: FloatArray, error: FloatArray, kp: FloatArray
    ) -> FloatArray:
        previous = self._previous_t
        if previous is not None and t > previous:
            dt = t - previous
            alpha = self.filter_time / (self.filter_time + dt)
            raw = (y - self._previous_y) / dt
            self.rate *= alpha
            self.rate += (1.0 - alpha) * raw
        self._previous_y[:] = y
        self._previous_t = t
        result: FloatArray = yd_dot + kp * error + self.kd * (yd_dot - self.rate)
        return result


#: Control-law ``type`` names of the project format.
CONTROL_LAWS: tuple[str, ...] = ("pd",)


def control_law_from_spec(spec: Mapping[str, Any], dimension: int) -> ControlLaw:
    """A control law from a project-file mapping: ``{type: pd, kd: 0.5, filter_time: 0.01}``.

    Raises:
        ValueError: an unknown type or key, or a value the law refuses (the message says).
    """
    kind = spec.get("type")
    if kind != "pd":
        raise ValueError(f"unknown control law {kind!r}; control laws: {', '.join(CONTROL_LAWS)}")
    unknown = sorted(set(spec) - {"type", "kd", "filter_time"})
    if unknown:
        raise ValueError(f"control law 'pd': unknown key(s) {', '.join(unknown)}")
    if "kd" not in spec:
        raise ValueError("control law 'pd': missing key 'kd'")
    return PDOnOutput(dimension, spec["kd"], float(spec.get("filter_time", 0.01)))
