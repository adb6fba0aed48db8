"""Priority solvers: the iTaSC WDLS solver and two QP solvers, and their registry.

:data:`SOLVERS` is the one list of solver names (``solver.type`` of a project): the
application, the project schema's check, the catalogue and the front end read it.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass
from typing import Any, Literal

from studio.solvers.base import PrioritySolver
from studio.solvers.cascade_qp import CascadeQPSolver
from studio.solvers.wdls import WDLSPrioritySolver
from studio.solvers.weighted_qp import WeightedQPSolver

#: The solvers by ``solver.type``, in the order the studio offers them.
SOLVERS: dict[str, type[PrioritySolver]] = {
    "wdls": WDLSPrioritySolver,
    "weighted_qp": WeightedQPSolver,
    "cascade_qp": CascadeQPSolver,
}

#: The solver names, in :data:`SOLVERS`'s order.
SOLVER_NAMES: tuple[str, ...] = tuple(SOLVERS)


@dataclass(frozen=True)
class SolverKind:
    """What a solver of :data:`SOLVERS` offers, as forms and the studio show it."""

    #: ``solver.type`` in a project.
    name: str
    #: The first line of the solver class's docstring.
    summary: str
    #: ``strict`` (a lower level works in the higher levels' null space) or ``weighted``.
    priorities: Literal["strict", "weighted"]
    #: Whether joint-velocity bounds (joint limits) are enforced.
    joint_velocity_bounds: bool
    #: Whether inequality rows (range outputs, collision pairs) are kept exactly.
    inequalities: bool


def solver_kinds() -> list[SolverKind]:
    """Every solver of :data:`SOLVERS`, in its order, with what it supports (read from the
    solver classes' attributes)."""
    kinds = []
    for name, solver in SOLVERS.items():
        doc = inspect.getdoc(solver) or ""
        kinds.append(SolverKind(
            name=name,
            summary=doc.strip().splitlines()[0] if doc.strip() else name,
            priorities=solver.priorities,
            joint_velocity_bounds=solver.supports_bounds,
            inequalities=solver.supports_distance_constraints,
        ))
    return kinds


def make_solver(kind: str, **options: Any) -> PrioritySolver:
    """A new solver of type ``kind`` with its constructor ``options``.

    Raises:
        ValueError: an unknown ``kind`` (the message lists the solvers) or bad options.
    """
    if kind not in SOLVERS:
        raise ValueError(f"unknown solver {kind!r}; solvers: {', '.join(SOLVERS)}")
    try:
        return SOLVERS[kind](**options)
    except (TypeError, ValueError) as error:
        raise ValueError(f"solver {kind!r}: {error}") from error
