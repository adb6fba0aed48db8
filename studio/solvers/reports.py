"""Per-solve diagnostics of the priority solvers: which constraint gave way, OSQP status.

A solver that relaxes constraints (the QP solvers make them *elastic* with slack variables so
that the problem is never infeasible) tells after every :meth:`solve` which constraint gave
way and by how much. The report is cheap to produce: the solver stores the amounts as NumPy
arrays and the list of :class:`SlackEntry` objects is built only when :attr:`SolveReport.slacks`
is read.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from studio.solvers.levels import FloatArray

__all__ = ["SLACK_THRESHOLD", "SlackEntry", "SlackKind", "SolveReport"]

#: A slack counts (is reported) when the constraint gave way by more than this
#: [units of the row: output velocity, or rad/s resp. m/s for joint bounds].
SLACK_THRESHOLD = 1e-7

SlackKind = Literal["equality", "inequality", "bound"]


@dataclass(frozen=True, slots=True)
class SlackEntry:
    """One constraint that gave way in a solve.

    Attributes:
        level: Index of the priority level in the ``levels`` given to ``solve`` (0 = highest);
            ``-1`` for a joint-velocity bound.
        row: Row of the level (``0 … m−1``), or the joint index for a bound.
        amount: By how much the constraint gave way (≥ 0): ``|A q̇ − ẏ°d|`` for an equality
            row, the distance of ``A q̇`` outside ``[ẏmin, ẏmax]`` for an inequality row, and
            for a bound the amount by which ``lower`` exceeded ``upper`` (the solver then used
            their midpoint).
        kind: ``"equality"``, ``"inequality"`` or ``"bound"``.
    """

    level: int
    row: int
    amount: float
    kind: SlackKind


class SolveReport:
    """Diagnostics of one ``solve`` call.

    Attributes:
        solver: Name of the solver (``weighted_qp``, ``cascade_qp``, ``wdls``).
        statuses: OSQP status string of every QP solved in this call (in order; one for the
            weighted QP, one per solved level for the cascade; empty for WDLS).
        iterations: ADMM iterations of every QP solved in this call (0 for a certified one).
        certified: For every QP solved in this call, whether its solution came from the
            certified shortcut (the KKT solution on the previous tick's active set, verified
            to be the optimum; no ADMM run: see :mod:`studio.solvers.osqp_problem`).
        setup: Whether the OSQP problem(s) were (re)built in this call (the structure of the
            levels changed, or this was the first call).
        setup_count: How many times the solver has built its OSQP problems so far.
    """

    __slots__ = (
        "_amounts",
        "_kinds",
        "_levels",
        "_rows",
        "_slacks",
        "_thresholds",
        "certified",
        "iterations",
        "setup",
        "setup_count",
        "solver",
        "statuses",
    )

    def __init__(
        self,
        solver: str,
        *,
        statuses: list[str] | None = None,
        iterations: list[int] | None = None,
        setup: bool = False,
        setup_count: int = 0,
    ) -> None:
        self.solver = solver
        self.statuses: list[str] = [] if statuses is None else statuses
        self.iterations: list[int] = [] if iterations is None else iterations
        self.certified: list[bool] = []
        self.setup = setup
        self.setup_count = setup_count
        self._amounts: list[FloatArray] = []
        self._levels: list[NDArray[np.intp]] = []
        self._rows: list[NDArray[np.intp]] = []
        self._kinds: list[SlackKind | NDArray[np.str_]] = []
        self._thresholds: list[float] = []
        self._slacks: list[SlackEntry] | None = None

    def add_amounts(
        self,
        amounts: FloatArray,
        level_of: NDArray[np.intp],
        row_of: NDArray[np.intp],
        kind: SlackKind | NDArray[np.str_],
        threshold: float = SLACK_THRESHOLD,
    ) -> None:
        """Record the rows whose ``amounts`` exceed ``threshold`` (entries are built lazily).

        Args:
            amounts: (k,) amount by which each candidate row gave way (≥ 0); the report
                keeps this array (pass a fresh one).
            level_of: (k,) level index of each candidate row.
            row_of: (k,) row index (within its level) of each candidate row.
            kind: Kind of all these rows, or (k,) the kind of each.
            threshold: Reporting threshold.
        """
        # Only stored here; the rows above the threshold are picked when slacks is read.
        self._amounts.append(amounts)
        self._levels.append(level_of)
        self._rows.append(row_of)
        self._kinds.append(kind)
        self._thresholds.append(threshold)
        self._slacks = None

    @property
    def slacks(self) -> list[SlackEntry]:
        """Every constraint that gave way by more than the threshold, in level/row order."""
        if self._slacks is None:
            entries: list[SlackEntry] = []
            for amounts, levels, rows, kind, threshold in zip(
                self._amounts,
                self._levels,
                self._rows,
                self._kinds,
                self._thresholds,
                strict=True,
            ):
                hits = np.flatnonzero(amounts > threshold)
                if not hits.size:
                    continue
                kinds = [kind] * hits.size if isinstance(kind, str) else kind[hits].tolist()
                for amount, level, row, row_kind in zip(
                    amounts[hits].tolist(),
                    levels[hits].tolist(),
                    rows[hits].tolist(),
                    kinds,
                    strict=True,
                ):
                    entries.append(SlackEntry(int(level), int(row), float(amount), row_kind))
            entries.sort(key=lambda entry: (entry.level, entry.row))
            self._slacks = entries
        return self._slacks

    @property
    def solved(self) -> bool:
        """Whether every QP of this call reported ``solved`` (vacuously true without QPs)."""
        return all(status == "solved" for status in self.statuses)

    def __repr__(self) -> str:
        return (
            f"SolveReport(solver={self.solver!r}, statuses={self.statuses!r}, "
            f"iterations={self.iterations!r}, certified={self.certified!r}, "
            f"setup={self.setup!r}, "
            f"setup_count={self.setup_count!r}, slacks={self.slacks!r})"
        )
