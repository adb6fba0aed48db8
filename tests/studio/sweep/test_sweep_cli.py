"""`itasc-studio sweep`: bad input gets a clear message before any run (and before Ray)."""

from __future__ import annotations

from pathlib import Path

import pytest

from studio.cli import main

TRACE_LINE = str(Path(__file__).resolve().parents[3] / "projects" / "trace_line")


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--param", "CC_TraceLine.kpp=1,3"], "closest are CC_TraceLine.kp"),
        (["--param", "CC_TraceLine.kp=1,-3"], "must not be negative"),
        (["--param", "CC_TraceLine.kp=1:3:0"], "is empty"),
        (["--param", "CC_TraceLine.kp=normal(1,)"], "normal(mu,sigma)"),
        (["--param", "CC_TraceLine.kp=normal(5,1)"], "give --samples"),
        (["--param", "CC_TraceLine.kp=1", "--objective", "tasks.CC_Nope.rms_error"],
         "no CC 'CC_Nope'"),
        (["--param", "CC_TraceLine.kp=1", "--objective", "max(1,"], "ends too early"),
        ([], "no --param given"),
    ],
)
def test_bad_input_is_refused_before_any_run(
    arguments: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    code = main(["sweep", TRACE_LINE, *arguments, "--duration", "1", "--out", str(out)])
    assert code == 2
    assert message in capsys.readouterr().err
    assert not out.exists()  # nothing written, no run started


def test_resume_needs_a_sweep_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sweep", "--resume", str(tmp_path)]) == 2
    assert "no sweep.json there" in capsys.readouterr().err
