"""The range outputs of a constraint-controller: ``ymin ≤ y ≤ ymax`` (one side may be open).

A range output becomes the inequality row

    K (ymin − y) ≤ ẏ ≤ K (ymax − y)        (K = the output's ``kp`` [1/s])

of its level, which the QP solvers enforce; inside the range it asks nothing. Its ``yd`` is
the nearest point of the range, ``clip(y, ymin, ymax)``, and its ``ẏd`` is 0. An angular
range closed on both sides reads the angle within ±π of the range's centre, so that a turn
of 2π does not count as leaving it. ``max_error`` bounds the distance to the range that the
bounds may ask for. :class:`OutputRanges` validates a CC's ranges once and keeps what the
tick needs; :meth:`OutputRanges.rates` is the tick's part of them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from studio.spatial import FloatArray, wrap_angle

#: ``{output: (ymin, ymax)}``; None (or ±inf) is an open side
Ranges = Mapping[str, tuple[float | None, float | None]]


class OutputRanges:
    """Which outputs of a CC are ranges, their bounds, and the masks the tick uses.

    Args:
        cc: the CC's name (for messages).
        outputs: the CC's output names.
        kp: the CC's gains (m,) [1/s]; a range output needs ``kp`` > 0.
        angular: 1 for an angular output, 0 for a length (m,).
        ranges: the range outputs; the others are equalities.

    Raises:
        ValueError: an unknown output, a malformed or empty range, open on both sides, or
            a range output without a positive gain (the message names the CC and output).
    """

    def __init__(self, cc: str, outputs: Sequence[str], kp: FloatArray, angular: FloatArray,
                 ranges: Ranges) -> None:
        m = len(outputs)
        #: ``equality`` or ``range`` per output.
        self.kinds: list[str] = ["equality"] * m
        self.ymin: FloatArray = np.full(m, -np.inf)
        self.ymax: FloatArray = np.full(m, np.inf)
        for output, bounds in ranges.items():
            row, low, high = _checked_range(cc, list(outputs), kp, output, bounds)
            self.kinds[row] = "range"
            self.ymin[row] = low
            self.ymax[row] = high
        is_range: NDArray[np.bool_] = np.array([k == "range" for k in self.kinds], dtype=bool)
        #: Which outputs are range outputs (m,).
        self.is_range = is_range
        self.any = bool(is_range.any())
        # finite stand-ins of the open sides (so that any kp ≥ 0 gives no inf·0), and masks
        self.ymin_finite = np.where(np.isfinite(self.ymin), self.ymin, 0.0)
        self.ymax_finite = np.where(np.isfinite(self.ymax), self.ymax, 0.0)
        self.no_min = ~np.isfinite(self.ymin)
        self.no_max = ~np.isfinite(self.ymax)
        self.any_no_min = bool(self.no_min.any())
        self.any_no_max = bool(self.no_max.any())
        self.all = bool(is_range.all())
        self.zero_rates = np.zeros(m)
        self.equality_mask = np.where(is_range, 0.0, 1.0)
        wrapped = is_range & (angular > 0) & ~self.no_min & ~self.no_max
        self.wrap = np.where(wrapped, 1.0, 0.0)
        self.centre = np.where(wrapped, 0.5 * (self.ymin_finite + self.ymax_finite), 0.0)
        self.any_wrapped = bool(wrapped.any())

    def rates(self, y: FloatArray, yd: FloatArray, yd_dot: FloatArray, kp: FloatArray,
              max_error: FloatArray | None
              ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """``yd``, ``ẏd`` with the range outputs' ``clip(y, ymin, ymax)`` and 0, and the
        velocity bounds ``K (ymin − y)``, ``K (ymax − y)`` (−inf/+inf on equality outputs
        and open sides); new arrays, the arguments untouched."""
        if self.any_wrapped:
            centre = self.centre
            y = y + self.wrap * (centre + wrap_angle(y - centre) - y)
        # nearest point of the range (equality rows: ymin = −inf, ymax = inf leave y as is)
        nearest = np.minimum(np.maximum(y, self.ymin), self.ymax)
        if self.all:
            yd, yd_dot = nearest, self.zero_rates
        else:
            yd = np.where(self.is_range, nearest, yd)
            yd_dot = yd_dot * self.equality_mask
        low = self.ymin_finite - y
        high = self.ymax_finite - y
        if max_error is not None:
            np.minimum(low, max_error, out=low)
            np.maximum(high, -max_error, out=high)
        ydot_min = np.multiply(kp, low, out=low)
        ydot_max = np.multiply(kp, high, out=high)
        if self.any_no_min:
            np.copyto(ydot_min, -np.inf, where=self.no_min)
        if self.any_no_max:
            np.copyto(ydot_max, np.inf, where=self.no_max)
        return yd, yd_dot, ydot_min, ydot_max


def _checked_range(cc: str, outputs: list[str], kp: FloatArray, output: str,
                   bounds: tuple[float | None, float | None]) -> tuple[int, float, float]:
    """The row and the bounds of one range output, or a ValueError saying what is wrong."""
    if output not in outputs:
        raise ValueError(
            f"CC {cc!r}: range for unknown output {output!r} (outputs: {', '.join(outputs)})"
        )
    low: float | None
    high: float | None
    try:
        low, high = bounds  # (a caller's list or tuple: checked here)
    except (TypeError, ValueError):
        raise ValueError(
            f"CC {cc!r}: range of {output!r} must be [ymin, ymax], got {bounds!r}"
        ) from None
    low_f = -math.inf if low is None else float(low)
    high_f = math.inf if high is None else float(high)
    if math.isnan(low_f) or math.isnan(high_f) or low_f == math.inf or high_f == -math.inf:
        raise ValueError(f"CC {cc!r}: range of {output!r} is invalid: {bounds!r}")
    if low_f > high_f:
        raise ValueError(f"CC {cc!r}: range of {output!r} has ymin {low_f} > ymax {high_f}")
    if math.isinf(low_f) and math.isinf(high_f):
        raise ValueError(f"CC {cc!r}: range of {output!r} is open on both sides")
    row = outputs.index(output)
    if kp[row] <= 0.0:
        raise ValueError(
            f"CC {cc!r}: range output {output!r} needs a gain kp > 0 (its velocity bounds "
            "are K (ymin − y) ≤ ẏ ≤ K (ymax − y))"
        )
    return row, low_f, high_f
