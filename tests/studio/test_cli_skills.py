"""``itasc-studio run`` with skills: ``--event T:NAME``, the report's FSM trace, and errors."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from studio.cli import main

REPOSITORY = Path(__file__).resolve().parents[2]
LASER = REPOSITORY / "projects" / "laser_tracing"
TRACE_LINE = REPOSITORY / "projects" / "trace_line"


def _run(tmp_path: Path, project: Path, *args: str) -> dict:  # type: ignore[type-arg]
    out = tmp_path / "report.json"
    assert main(["run", str(project), "--quiet", "--out", str(out), *args]) == 0
    report: dict = json.loads(out.read_text())  # type: ignore[type-arg]
    return report


def _composite_visits(report: dict) -> list[tuple[float, str]]:  # type: ignore[type-arg]
    states = {"TraceFigureOnTable", "TraceFigureOnTableAndBarrel", "HoldStill"}
    return [
        (entry["time"], state)
        for entry in report["fsm_trace"]
        if entry["machine"] == "itasc"
        for state in entry["entered"]
        if state in states
    ]


def test_events_move_the_composite_task_on_at_their_time(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    report = _run(tmp_path, LASER, "--duration", "3", "--event", "1.5:e_next",
                  "--event", "0.7:e_next")
    visits = _composite_visits(report)
    assert [state for _, state in visits] == [
        "TraceFigureOnTable", "TraceFigureOnTableAndBarrel", "HoldStill"]
    assert [t for t, _ in visits] == pytest.approx([0.0, 0.7, 1.5], abs=1e-9)
    sent = [(e["time"], e["name"]) for e in report["events"] if e["source"] == "cli"]
    assert sent == [(pytest.approx(0.7), "e_next"), (pytest.approx(1.5), "e_next")]
    triggers = [e["trigger"] for e in report["fsm_trace"]
                if e["machine"] == "itasc" and "HoldStill" in e["entered"]]
    assert triggers == ["e_next"]
    # the barrel task switched on when the composite task said so
    barrel = report["tasks"]["CC_LaserOnBarrel"]
    assert barrel["active_s"] == pytest.approx(3.0 - 0.7 - 0.002, abs=1e-9)
    assert report["warnings"] == []
    # the supervisor's step is timed, and counted as part of the tick
    assert 0 < report["skills_us"]["median"] < report["tick_us"]["median"]
    out = capsys.readouterr().out
    assert "skills (supervisor step, part of the tick): median" in out


def test_an_unused_event_is_a_warning(tmp_path: Path) -> None:
    report = _run(tmp_path, LASER, "--duration", "0.2", "--event", "0.1:e_nxt")
    assert any("e_nxt" in w for w in report["warnings"])
    assert [state for _, state in _composite_visits(report)] == ["TraceFigureOnTable"]


def test_an_emergency_stops_the_robots(tmp_path: Path) -> None:
    series = tmp_path / "series.csv"
    report = _run(tmp_path, LASER, "--duration", "1.0", "--event", "0.5:e_emergency",
                  "--series", str(series), "--series-rate", "500")
    emergencies = {e["machine"] for e in report["fsm_trace"] if e["target"] == "Emergency"}
    assert emergencies == {"application", "itasc", "TraceOnTable", "TraceOnBarrel"}
    lines = series.read_text().splitlines()
    header = lines[0].split(",")
    rows = [[float(v) for v in line.split(",")] for line in lines[1:]]
    qdot = [i for i, name in enumerate(header) if name.startswith("qdot:")]
    after = [row for row in rows if row[0] >= 0.5]
    assert after and all(row[i] == 0.0 for row in after for i in qdot)
    before = [row for row in rows if 0.1 < row[0] < 0.5]
    assert any(row[i] != 0.0 for row in before for i in qdot)
    # every task was switched off
    weights = [i for i, name in enumerate(header) if name.endswith(":wy_global")]
    assert all(after[-1][i] == 0.0 for i in weights)


def test_events_without_skills_are_only_logged(tmp_path: Path) -> None:
    report = _run(tmp_path, TRACE_LINE, "--duration", "0.2", "--event", "0.1:e_next")
    assert report["fsm_trace"] == []
    assert report["events"] == [{"time": 0.1, "name": "e_next", "source": "cli"}]
    assert any("no skills" in w for w in report["warnings"])
    assert report["skills_us"] is None


@pytest.mark.parametrize(
    "value",
    ["e_next", "x:e_next", "-1:e_next", "nan:e_next", "inf:e_next", "2:", "2:e-next",
     "2:e next", "2:e_done", ":e_next"],
)
def test_a_malformed_event_is_a_usage_error(
    value: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as raised:
        main(["run", str(LASER), "--duration", "0.1", "--event", value])
    assert raised.value.code == 2
    err = capsys.readouterr().err
    assert "--event" in err and "Traceback" not in err


def _broken_project(tmp_path: Path) -> Path:
    project = tmp_path / "laser_tracing"
    shutil.copytree(LASER, project)
    composite = project / "skills" / "composite_task.yaml"
    text = composite.read_text()
    text = text.replace("target: HoldStill}", "target: HoldStil}", 1)
    composite.write_text(text)
    task = project / "skills" / "tasks" / "trace_on_table.yaml"
    task.write_text(task.read_text().replace("target: HoldStill}", "target: HoldStilly}", 1))
    return project


def _line_of(path: Path, text: str) -> int:
    return next(i for i, line in enumerate(path.read_text().splitlines(), 1) if text in line)


def test_invalid_skills_are_reported_with_file_and_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    project = _broken_project(tmp_path)
    out = tmp_path / "report.json"
    assert main(["run", str(project), "--duration", "0.1", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err
    composite = project / "skills" / "composite_task.yaml"
    task = project / "skills" / "tasks" / "trace_on_table.yaml"
    assert f"{composite}:{_line_of(composite, 'HoldStil}')}:" in err
    assert "HoldStil" in err
    assert f"{task}:{_line_of(task, 'HoldStilly}')}:" in err
    assert "HoldStilly" in err
    assert not out.exists()
