"""Priority solvers: the iTaSC WDLS solver and two QP solvers, and their registry.

:data:`SOLVERS` is the one list of solver names (``solver.type`` of a project): the
application, the project schema's check, the catalogue and the front end read it.
"""

from __future__ import annotations

from typing import Any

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
