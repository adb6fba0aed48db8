"""The files of a sweep: ``results.csv`` (a row per run, written as each run finishes),
``summary.json`` and ``sweep.json`` (the plan, read back by ``--resume``).

``results.csv`` columns: ``run``, one per parameter (the name as given), ``objective``,
``CC:rms_error``, ``CC:max_error``, ``CC:final_error`` per CC (per CC and unit,
``CC[m]:…`` and ``CC[rad]:…``, for a CC whose outputs mix metres and radians),
``saturations``, ``finite``,
``wall_s`` (the run in its worker [s]) and ``error`` (empty when the run succeeded; a
failed run has an empty objective).
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from studio.sweep.plan import SweepPlan
from studio.sweep.worker import RunOutcome

__all__ = ["RESULTS_FILE", "SUMMARY_FILE", "SWEEP_FILE", "ResultRow", "ResultsFile", "best_row"]

RESULTS_FILE = "results.csv"
SUMMARY_FILE = "summary.json"
SWEEP_FILE = "sweep.json"
PLOT_FILE = "objective.png"
#: The figures of each CC in results.csv (from the run report's ``tasks``).
TASK_FIGURES = ("rms_error", "max_error", "final_error")
#: The other figures of a row (besides the objective and the error).
RUN_FIGURES = ("saturations", "finite", "wall_s")


@dataclass
class ResultRow:
    """A finished run: its values (by parameter name) and its outcome."""

    index: int
    params: dict[str, Any]
    objective: float
    error: str = ""
    cells: dict[str, str] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """The run finished with a finite objective."""
        return not self.error and math.isfinite(self.objective)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (a non-finite objective is null)."""
        return {
            "run": self.index,
            "params": self.params,
            "objective": self.objective if math.isfinite(self.objective) else None,
            "error": self.error,
            "cells": self.cells,
        }


def columns(plan: SweepPlan, task_labels: list[str]) -> list[str]:
    """The header of results.csv (``task_labels``: see :func:`worker.task_labels`)."""
    figures = [f"{label}:{what}" for label in task_labels for what in TASK_FIGURES]
    return ["run", *plan.names, "objective", *figures, "saturations", "finite", "wall_s", "error"]


def _number(value: float) -> str:
    return "" if math.isnan(value) else repr(float(value))


def row_of(plan: SweepPlan, outcome: RunOutcome) -> ResultRow:
    """The row of an outcome."""
    params = plan.values_of(plan.runs[outcome.index])
    cells: dict[str, str] = {}
    for cc, (rms, maximum, final) in outcome.tasks.items():
        cells[f"{cc}:rms_error"] = _number(rms)
        cells[f"{cc}:max_error"] = _number(maximum)
        cells[f"{cc}:final_error"] = _number(final)
    cells["saturations"] = "" if outcome.error else str(outcome.saturations)
    cells["finite"] = "" if outcome.error else str(outcome.finite).lower()
    cells["wall_s"] = f"{outcome.wall_s:.4f}"
    return ResultRow(outcome.index, params, outcome.objective, outcome.error, cells)


class ResultsFile:
    """results.csv of a sweep folder: appended row by row (each flushed), read back."""

    def __init__(self, folder: Path, header: list[str]) -> None:
        self.path = Path(folder) / RESULTS_FILE
        self.header = header

    def read(self, plan: SweepPlan) -> dict[int, ResultRow]:
        """The rows already in the file (for ``--resume``), by run index.

        Raises:
            ValueError: the file's header is not this sweep's.
        """
        if not self.path.is_file():
            return {}
        with self.path.open(newline="", encoding="utf-8") as handle:
            reader = csv.DictReader(handle)
            if reader.fieldnames != self.header:
                raise ValueError(f"{self.path} has other columns than this sweep")
            rows: dict[int, ResultRow] = {}
            for record in reader:
                try:
                    index = int(record["run"])
                    run = plan.runs[index]
                except (ValueError, IndexError):
                    continue  # a line cut off by an interruption
                objective = float(record["objective"]) if record["objective"] else math.nan
                cells = {k: v for k, v in record.items() if ":" in k or k in RUN_FIGURES}
                params = plan.values_of(run)
                rows[index] = ResultRow(index, params, objective, record["error"], cells)
        return rows

    def open_for_append(self) -> Any:
        """The file opened for appending rows (the header written if it is new)."""
        new = not self.path.is_file() or self.path.stat().st_size == 0
        handle = self.path.open("a", newline="", encoding="utf-8")
        if new:
            csv.writer(handle).writerow(self.header)
            handle.flush()
        return handle

    def append(self, handle: Any, row: ResultRow) -> None:
        """Write one row and flush it (an interrupted sweep keeps it)."""
        values = {
            "run": str(row.index),
            **{name: _cell(value) for name, value in row.params.items()},
            "objective": _number(row.objective),
            **row.cells,
            "error": row.error,
        }
        csv.writer(handle).writerow([values.get(column, "") for column in self.header])
        handle.flush()


def _cell(value: Any) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return repr(value)
    return str(value)


def best_row(rows: list[ResultRow]) -> ResultRow | None:
    """The successful row with the smallest objective (the first of equals), or None."""
    good = [row for row in rows if row.ok]
    return min(good, key=lambda row: (row.objective, row.index)) if good else None


def write_json(path: Path, data: dict[str, Any]) -> None:
    """Write JSON (indented, a newline at the end)."""
    path.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
