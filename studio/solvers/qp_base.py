"""What the two QP priority solvers share: options, OSQP settings, the structure cache.

:class:`QPSolverBase` holds the options common to :class:`~studio.solvers.weighted_qp.
WeightedQPSolver` and :class:`~studio.solvers.cascade_qp.CascadeQPSolver` (regularisation
``ε``, slack weight, OSQP tolerance and iteration limit, polishing), validates them, builds
the OSQP settings once, and keeps the per-structure buffers: a subclass builds its structure
(stacked levels and persistent OSQP problems) in :meth:`QPSolverBase._build` and gets it
back from :meth:`QPSolverBase._begin`, rebuilt only when the structure of the levels changes
(rows per level, inequality rows, n, bounds given or not; see
:func:`~studio.solvers.qp_stack.structure_key`).
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Sequence
from typing import ClassVar, Generic, TypeVar

import numpy as np
from numpy.typing import NDArray

from studio.solvers.base import PrioritySolver
from studio.solvers.levels import FloatArray, PriorityLevel
from studio.solvers.osqp_problem import check_qp_options, qp_settings
from studio.solvers.qp_stack import (
    LevelStack,
    StructureKey,
    joint_count,
    joint_weights,
    structure_key,
    velocity_box,
)
from studio.solvers.reports import SolveReport

__all__ = ["QPSolverBase", "QPStructure"]


class QPStructure:
    """Buffers of one structure of the levels; subclasses add their OSQP problems.

    Attributes:
        stack: The stacked rows of all levels (:class:`LevelStack`).
        nb: Number of box rows (n with bounds, else 0).
    """

    def __init__(
        self, n: int, rows: list[int], inequality: list[NDArray[np.bool_] | None], has_bounds: bool
    ) -> None:
        self.stack = LevelStack(n, rows, inequality)
        self.nb = n if has_bounds else 0


StructureT = TypeVar("StructureT", bound=QPStructure)

#: The consistent joint-velocity box ``(lower, upper, crossed)`` of :func:`velocity_box`, or None.
Box = tuple[FloatArray, FloatArray, FloatArray] | None


class QPSolverBase(PrioritySolver, Generic[StructureT]):
    """Options, settings, structure cache and report of the QP priority solvers.

    Args:
        regularization: ``ε`` of the regularisation ``ε q̇ᵀ Wq q̇`` (≥ 0) [cost per (rad/s)²].
        slack_weight: Weight factor of the elastic rows (> 0); its meaning is the solver's.
        eps: Absolute and relative OSQP tolerance (> 0).
        max_iter: OSQP iteration limit per QP (≥ 1).
        polishing: Polish the ADMM solution on its active set (exact to ~1e-10; recommended;
            see :meth:`~studio.solvers.osqp_problem.PersistentQP._polish`), which also enables
            the certified shortcut.

    Raises:
        ValueError: On an out-of-range argument.

    Attributes:
        last_report: Diagnostics of the last ``solve`` (:class:`SolveReport`).
    """

    supports_bounds = True
    supports_distance_constraints = True
    #: Constructor options shown by ``repr``, in order.
    _repr_options: ClassVar[tuple[str, ...]] = (
        "regularization",
        "slack_weight",
        "eps",
        "max_iter",
        "polishing",
    )

    def __init__(
        self,
        *,
        regularization: float,
        slack_weight: float,
        eps: float,
        max_iter: int,
        polishing: bool,
    ) -> None:
        check_qp_options(
            type(self).__name__,
            regularization=regularization,
            slack_weight=slack_weight,
            eps=eps,
            max_iter=max_iter,
        )
        self.regularization = float(regularization)
        self.slack_weight = float(slack_weight)
        self.eps = float(eps)
        self.max_iter = int(max_iter)
        self.polishing = bool(polishing)
        self._settings: dict[str, object] = qp_settings(eps=self.eps, max_iter=self.max_iter)
        self._key: StructureKey | None = None
        self._structure: StructureT | None = None
        self._setup_count = 0
        self._ones: dict[int, FloatArray] = {}
        self.last_report = SolveReport(self.name)

    def __repr__(self) -> str:
        options = ", ".join(f"{name}={getattr(self, name)!r}" for name in self._repr_options)
        return f"{type(self).__name__}({options})"

    @abstractmethod
    def _build(
        self, n: int, rows: list[int], inequality: list[NDArray[np.bool_] | None], has_bounds: bool
    ) -> StructureT:
        """The buffers and OSQP problems of a new structure (called when it changes)."""

    def _begin(
        self,
        levels: Sequence[PriorityLevel],
        wq: FloatArray | None,
        lower: FloatArray | None,
        upper: FloatArray | None,
    ) -> tuple[StructureT, int, Box, FloatArray, SolveReport]:
        """Validate the input, (re)build the structure if needed and stack the levels.

        Returns:
            ``(structure, n, box, weights, report)``: the structure with the current values
            in its stack, the number of joints, the consistent velocity box
            (:func:`velocity_box`; None without bounds), the validated joint weights and a
            fresh report (``setup`` tells whether the structure was built now).

        Raises:
            ValueError: On inconsistent shapes, a negative ``wy`` or an invalid ``wq``, or if
                there are no levels and no ``wq``/bounds to tell n.
        """
        n = joint_count(levels, wq, lower, upper)
        box = velocity_box(lower, upper, n)
        key, rows, inequality = structure_key(levels, n, box is not None)
        weights = joint_weights(wq, n, self._ones)
        setup = False
        structure = self._structure
        if key != self._key or structure is None:
            structure = self._build(n, rows, inequality, box is not None)
            self._structure = structure
            self._key = key
            self._setup_count += 1
            setup = True
        structure.stack.fill(levels)
        report = SolveReport(self.name, setup=setup, setup_count=self._setup_count)
        return structure, n, box, weights, report
