"""The itasc-studio command line: run, validate, bench, and their errors."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from studio.cli import main

REPOSITORY = Path(__file__).resolve().parents[2]
TRACE_LINE = REPOSITORY / "projects" / "trace_line"

REPORT_KEYS = {
    "project",
    "rate_hz",
    "duration_s",
    "steps",
    "tick_us",
    "tasks",
    "loop_closure_residual_max",
    "limit_saturations",
    "fsm_trace",
    "events",
}


def test_run_writes_the_report_and_series(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "report.json"
    series = tmp_path / "series.csv"
    code = main(
        ["run", str(TRACE_LINE), "--duration", "1", "--rate", "250", "--out", str(out),
         "--series", str(series), "--series-rate", "50"]
    )
    assert code == 0
    report = json.loads(out.read_text())
    assert set(report) >= REPORT_KEYS
    assert report["project"] == "trace_line"
    assert report["rate_hz"] == 250
    assert report["steps"] == 250
    assert math.isclose(report["duration_s"], 1.0)
    assert set(report["tick_us"]) == {"median", "p99", "max"}
    assert 0 < report["tick_us"]["median"] <= report["tick_us"]["p99"] <= report["tick_us"]["max"]
    task = report["tasks"]["CC_TraceLine"]
    # a pose task has metres and radians: errors per output and per unit, never summed
    assert set(task) == {"priority", "active_s", "outputs", "by_unit"}
    assert task["priority"] == 1
    assert math.isclose(task["active_s"], 1.0)
    assert set(task["by_unit"]) == {"m", "rad"}
    for errors in task["by_unit"].values():
        assert 0 <= errors["rms_error"] <= errors["max_error"] < 1e-3
    assert {o: e["unit"] for o, e in task["outputs"].items()} == {
        "x": "m", "y": "m", "z": "m", "rx": "rad", "ry": "rad", "rz": "rad"}
    assert report["loop_closure_residual_max"] < 1e-10
    assert report["fsm_trace"] == [] and report["events"] == []
    lines = series.read_text().splitlines()
    assert lines[0].startswith("t,q:Robot.panda_joint1")
    assert "CC_TraceLine:error:m" in lines[0] and "CC_TraceLine:error:rad" in lines[0]
    assert "CC_TraceLine:error," not in lines[0]  # no norm over metres and radians
    assert len(lines) == 1 + 50  # 50 Hz for 1 s
    assert "CC_TraceLine" in capsys.readouterr().out


def test_validate_valid_project(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", str(TRACE_LINE)]) == 0
    assert "valid" in capsys.readouterr().out


def test_validate_reports_an_unknown_frame_without_traceback(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = (TRACE_LINE / "project.yaml").read_text().replace("o2: top_table", "o2: top_tabel")
    (tmp_path / "project.yaml").write_text(text)
    assert main(["validate", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert "unknown object frame 'top_tabel'" in err
    assert "Traceback" not in err


def test_missing_project_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", str(tmp_path), "--duration", "1"]) == 1
    assert "no project file" in capsys.readouterr().err


def test_schema_errors_name_the_field(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = (TRACE_LINE / "project.yaml").read_text().replace("rate_hz: 500", "rate_hz: -5")
    (tmp_path / "project.yaml").write_text(text)
    assert main(["validate", str(tmp_path)]) == 1
    assert "rate_hz" in capsys.readouterr().err


def test_bad_duration_is_a_usage_error() -> None:
    with pytest.raises(SystemExit) as raised:
        main(["run", str(TRACE_LINE), "--duration", "-1"])
    assert raised.value.code == 2


def test_bench_quick_writes_cases(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    cases = json.loads(out.read_text())["cases"]
    # the real applications (with their skills) and the scale family, printed and written
    new_rows = ["laser_tracing/weighted_qp", "laser_tracing_uncertain/weighted_qp"] + [
        f"pandas_{n}/{solver}"
        for n in (1, 2, 4, 8)
        for solver in ("wdls", "weighted_qp", "cascade_qp")
    ]
    for name in new_rows:
        assert name in cases
        assert any(line.startswith(name + " ") for line in printed.splitlines()), name
    assert cases["laser_tracing/weighted_qp"]["active_ccs"] == 6
    for solver in ("wdls", "weighted_qp", "cascade_qp"):
        last = cases[f"pandas_8/{solver}"]
        assert math.isfinite(last["growth_exponent"]) and last["ratio_over_pandas_1"] > 0
        assert "growth_exponent" in printed
    if "panda_frame/pink" in cases:  # the bench extra is installed
        assert cases["panda_frame/pink"]["ratio_pink_over_trace_line_wdls"] > 0
    assert {"trace_line/wdls", "trace_line/wdls:solver"} <= set(cases)
    for project in ("trace_line", "keep_distance"):
        for solver in ("weighted_qp", "cascade_qp"):
            assert {f"{project}/{solver}", f"{project}/{solver}:solver"} <= set(cases)
    for case in cases.values():
        assert 0 < case["tick_us_median"] <= case["tick_us_p99"]


@pytest.mark.parametrize("solver", ["weighted_qp", "cascade_qp"])
def test_run_with_another_solver(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], solver: str
) -> None:
    out = tmp_path / "report.json"
    code = main(["run", str(TRACE_LINE), "--duration", "0.5", "--solver", solver,
                 "--out", str(out)])
    assert code == 0
    report = json.loads(out.read_text())
    assert report["solver"] == solver
    assert report["joint_limits"] is True
    assert report["slacks"] == {}
    assert max(e["max_error"] for e in report["tasks"]["CC_TraceLine"]["by_unit"].values()) < 1e-3
    assert f"solver {solver}" in capsys.readouterr().out


def test_run_keep_distance_reports_its_range(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "report.json"
    project = REPOSITORY / "projects" / "keep_distance"
    assert main(["run", str(project), "--duration", "1", "--out", str(out)]) == 0
    report = json.loads(out.read_text())
    assert report["solver"] == "cascade_qp"
    assert set(report["ranges"]) == {"CC_KeepDistance.distance"}
    assert report["ranges"]["CC_KeepDistance.distance"]["range"] == [0.2, 0.3]
    assert "range CC_KeepDistance.distance [0.2, 0.3]" in capsys.readouterr().out


def test_an_unknown_solver_is_a_clear_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", str(TRACE_LINE), "--duration", "0.1", "--solver", "qpoases"]) == 1
    err = capsys.readouterr().err
    assert "unknown solver 'qpoases'; solvers: wdls, weighted_qp, cascade_qp" in err
    assert "Traceback" not in err


def test_validate_keep_distance(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", str(REPOSITORY / "projects" / "keep_distance")]) == 0
    assert "valid" in capsys.readouterr().out


@pytest.mark.parametrize("command", ["run", "validate", "bench"])
def test_help_of_each_command(command: str) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "studio.cli", command, "--help"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0
    assert "usage: itasc-studio" in result.stdout
