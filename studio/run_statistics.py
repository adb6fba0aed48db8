"""Statistics a headless run gathers tick by tick (:mod:`studio.run`): task errors in their
units, range outputs, slacks, loop closures, and the summary of a duration array.

Task errors are kept per output and per *unit kind* (``m``, ``rad``), never summed across
kinds: a CC on a pose has outputs in metres and in radians, and ``‖(e_x, e_rx)‖`` has no
unit. Per output ``e_i = yd_i − y_i`` (angles wrapped; a range output's distance outside its
range) the report has ``rms = √(Σ_t e_i² / T)``, ``max = max_t |e_i|`` and ``final``; per
unit kind ``u`` with the outputs ``O_u`` of that unit the norm ``‖e_u‖ = √(Σ_{i∈O_u} e_i²)``
gives ``rms = √(Σ_t ‖e_u‖² / T)``, ``max_t ‖e_u‖`` and the final one. ``T`` counts the ticks
in which the CC was active (``Wy_global`` > 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from studio.application import Application
from studio.solvers.reports import SlackEntry, SolveReport
from studio.spatial import FloatArray
from studio.tasks.constraint import ConstraintController

#: Distance outside a range [SI units] that counts as outside in the report.
RANGE_TOLERANCE = 1e-6
#: A solver's slack entry counts as "gave way" in the report above this amount (the
#: solvers' own threshold is at their numerical accuracy; the QP bounds hold to 1e-6).
SLACK_TOLERANCE = 1e-6


def unit_kinds(units: list[str]) -> tuple[list[str], FloatArray]:
    """The unit kinds of a CC's outputs (sorted) and the (m × k) 0/1 matrix whose entry
    (i, k) is 1 when output i is of kind k: ``(e * e) @ matrix`` are the squared error
    norms per kind, ``‖e_u‖² = Σ_{i∈O_u} e_i²``."""
    kinds = sorted(set(units))
    matrix: FloatArray = np.array(
        [[1.0 if unit == kind else 0.0 for kind in kinds] for unit in units]
    ).reshape(len(units), len(kinds))
    return kinds, matrix


def error_summary(rms: float, maximum: float, final: float) -> dict[str, float]:
    """The three error figures of the report, under their report names."""
    return {"rms_error": rms, "max_error": maximum, "final_error": final}


class TaskStatistics:
    """One CC's errors while it is active, per output and per unit kind."""

    def __init__(self, cc: ConstraintController) -> None:
        self.cc = cc
        self.units = cc.output_units
        self.unit_kinds, self._unit_matrix = unit_kinds(self.units)
        m = cc.dimension
        self.sum_squared: FloatArray = np.zeros(m)
        self.maximum: FloatArray = np.zeros(m)
        self.final: FloatArray = np.zeros(m)
        self.unit_maximum: FloatArray = np.zeros(len(self.unit_kinds))
        self.unit_final: FloatArray = np.zeros(len(self.unit_kinds))
        self.active_ticks = 0

    def record(self) -> None:
        """Count the CC's current error (call after each tick; nothing while it is off)."""
        cc = self.cc
        if cc.wy_global <= 0.0:
            return
        error = cc.error
        squared = error * error
        self.sum_squared += squared
        magnitude = np.abs(error)
        np.maximum(self.maximum, magnitude, out=self.maximum)
        self.final = magnitude
        norms = np.sqrt(squared @ self._unit_matrix)
        np.maximum(self.unit_maximum, norms, out=self.unit_maximum)
        self.unit_final = norms
        self.active_ticks += 1

    def report(self, rate_hz: float) -> dict[str, Any]:
        """``priority``, ``active_s``, ``outputs`` {output: {``unit``, errors}} and
        ``by_unit`` {unit: errors}; with a single unit kind the errors also at the top."""
        ticks = self.active_ticks
        rms = np.sqrt(self.sum_squared / ticks) if ticks else np.zeros_like(self.sum_squared)
        outputs = {
            name: {"unit": self.units[i], **error_summary(
                float(rms[i]), float(self.maximum[i]), float(self.final[i])
            )}
            for i, name in enumerate(self.cc.output_names)
        }
        unit_sum = self.sum_squared @ self._unit_matrix
        by_unit = {
            kind: error_summary(
                math.sqrt(float(unit_sum[k]) / ticks) if ticks else 0.0,
                float(self.unit_maximum[k]),
                float(self.unit_final[k]),
            )
            for k, kind in enumerate(self.unit_kinds)
        }
        entry: dict[str, Any] = {"priority": self.cc.priority, "active_s": ticks / rate_hz}
        if len(by_unit) == 1:
            (single,) = by_unit.values()
            entry.update(single)
        entry["outputs"] = outputs
        entry["by_unit"] = by_unit
        return entry


@dataclass
class RangeStatistics:
    """The observed extremes of one range output and how far and how often it was outside."""

    cc: ConstraintController
    row: int
    low: float
    high: float
    y_min: float = math.inf
    y_max: float = -math.inf
    outside_max: float = 0.0
    outside_ticks: int = 0

    def record(self) -> None:
        y = float(self.cc.y[self.row])
        self.y_min = min(self.y_min, y)
        self.y_max = max(self.y_max, y)
        outside = abs(float(self.cc.error[self.row]))
        if outside > RANGE_TOLERANCE:
            self.outside_ticks += 1
            self.outside_max = max(self.outside_max, outside)

    def report(self) -> dict[str, Any]:
        return {
            "range": [
                self.low if math.isfinite(self.low) else None,
                self.high if math.isfinite(self.high) else None,
            ],
            "y_min": self.y_min,
            "y_max": self.y_max,
            "outside_max": self.outside_max,
            "outside_ticks": self.outside_ticks,
        }


def range_statistics(app: Application) -> dict[str, RangeStatistics]:
    """A :class:`RangeStatistics` per range output, named ``CC.output``."""
    return {
        f"{cc.name}.{output}": RangeStatistics(cc, row, float(cc.ymin[row]), float(cc.ymax[row]))
        for cc in app.ccs.values()
        for row, output in enumerate(cc.output_names)
        if cc.kinds[row] == "range"
    }


class SlackStatistics:
    """Every constraint that gave way in the solver by more than :data:`SLACK_TOLERANCE`."""

    def __init__(self, app: Application) -> None:
        self.app = app
        self.ticks: dict[str, int] = {}
        self.maximum: dict[str, float] = {}

    def record(self) -> None:
        for slack in _slack_entries(self.app.solver):
            if slack.amount <= SLACK_TOLERANCE:
                continue
            label = self.app.slack_label(slack.level, slack.row, slack.kind)
            self.ticks[label] = self.ticks.get(label, 0) + 1
            self.maximum[label] = max(self.maximum.get(label, 0.0), slack.amount)

    def report(self) -> dict[str, dict[str, float]]:
        return {name: {"ticks": self.ticks[name], "max": self.maximum[name]} for name in self.ticks}


def _slack_entries(solver: object) -> list[SlackEntry]:
    """The constraints that gave way in the solver's last solve (none for WDLS)."""
    report = getattr(solver, "last_report", None)
    if isinstance(report, SolveReport):
        return report.slacks
    return []


@dataclass
class ChainStatistics:
    """A VKC's worst loop-closure residual, most Newton iterations, near-singular ticks."""

    residual_max: float = 0.0
    iterations_max: int = 0
    near_singular_ticks: int = 0

    def report(self) -> dict[str, Any]:
        return {
            "residual_max": self.residual_max,
            "iterations_max": self.iterations_max,
            "near_singular_ticks": self.near_singular_ticks,
        }


def duration_summary(nanoseconds: np.ndarray[Any, Any]) -> dict[str, float]:
    """``median``, ``p99`` and ``max`` [µs] of durations given in ns."""
    micro = nanoseconds / 1e3
    return {
        "median": float(np.median(micro)),
        "p99": float(np.percentile(micro, 99)),
        "max": float(micro.max()),
    }
