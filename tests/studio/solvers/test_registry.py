"""The solver registry (:data:`studio.solvers.SOLVERS`) is the one list of solver names:
the project format's ``solver.type`` takes exactly these, and the application builds each."""

from __future__ import annotations

from typing import get_args

import pytest

from studio.project.schema import SOLVER_TYPES, SolverType
from studio.solvers import SOLVER_NAMES, SOLVERS, make_solver


def test_the_schema_takes_the_registry_s_names() -> None:
    assert get_args(SolverType) == SOLVER_NAMES == SOLVER_TYPES


@pytest.mark.parametrize("kind", SOLVER_NAMES)
def test_every_registered_solver_is_made_by_name(kind: str) -> None:
    solver = make_solver(kind)
    assert isinstance(solver, SOLVERS[kind]) and solver.name == kind


def test_an_unknown_solver_lists_the_registry() -> None:
    with pytest.raises(ValueError, match="unknown solver 'ldl'; solvers: wdls, weighted_qp"):
        make_solver("ldl")
    with pytest.raises(ValueError, match="solver 'wdls'"):
        make_solver("wdls", no_such_option=1)
