"""``python -m studio.kernels`` (run by scripts/bootstrap.sh) compiles the tick's kernels."""

from __future__ import annotations

import pytest

from studio.kernels import main, warm_kernels
from studio.solvers import SOLVER_NAMES
from studio.solvers.compiled_kkt import weighted_box_tick
from studio.tasks.lapack_kernels import solve_vector


def test_warming_builds_every_solver_and_compiles_the_tick_kernels() -> None:
    lines: list[str] = []
    seconds = warm_kernels(lines.append)
    assert list(seconds) == list(SOLVER_NAMES)
    assert all(value > 0.0 for value in seconds.values())
    assert [line.split(" for ")[1].split(":")[0] for line in lines] == list(SOLVER_NAMES)
    # the weighted QP's certified tick and the VKC's LAPACK kernel are compiled now
    assert weighted_box_tick.signatures
    assert solve_vector.signatures


def test_the_command_line_prints_each_solver_s_time(capsys: pytest.CaptureFixture[str]) -> None:
    assert main([]) == 0
    printed = capsys.readouterr().out.splitlines()
    assert len(printed) == len(SOLVER_NAMES)
    assert all(line.startswith("[setup] control-tick kernels for ") for line in printed)
