"""Sweeps on a real local Ray (one instance for the module): rows, the best setting,
failures recorded, Ctrl-C keeps the rows, --resume runs only what is missing."""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterator
from pathlib import Path

import pytest

pytest.importorskip("ray")

from studio.sweep.engine import RayEngine
from studio.sweep.results import ResultRow
from studio.sweep.runner import SweepProgress, prepare_sweep, run_sweep

PROJECTS = Path(__file__).resolve().parents[3] / "projects"
TRACE_LINE = PROJECTS / "trace_line"


@pytest.fixture(scope="module")
def engine() -> Iterator[RayEngine]:
    with RayEngine(workers=2) as ray_engine:
        yield ray_engine


def _rows(out: Path) -> list[dict[str, str]]:
    with (out / "results.csv").open(newline="") as handle:
        return list(csv.DictReader(handle))


def test_kp_sweep_rows_summary_and_best(engine: RayEngine, tmp_path: Path) -> None:
    setup = prepare_sweep(TRACE_LINE, ["CC_TraceLine.kp=1,3,10,30"], duration_s=1.0)
    summary = run_sweep(setup, engine, tmp_path)
    rows = _rows(tmp_path)
    assert sorted(int(row["run"]) for row in rows) == [0, 1, 2, 3]
    assert all(row["error"] == "" and row["finite"] == "true" for row in rows)
    best = min(rows, key=lambda row: float(row["objective"]))
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved == json.loads(json.dumps(summary))
    assert saved["engine"] == "ray" and saved["ray"]["num_cpus"] == 2
    assert saved["ray"]["address"] == "local"
    assert saved["runs"] == 4 and saved["failed"] == 0 and saved["runs_per_s"] > 0
    assert saved["best"]["params"] == {"CC_TraceLine.kp": float(best["CC_TraceLine.kp"])}
    assert saved["best"]["objective"] == float(best["objective"])
    # the default objective: the one CC's worst rms error over its units (metres and
    # radians apart; no saturations); a larger kp tracks the moving line more closely
    for row in rows:
        assert float(row["objective"]) == max(float(row["CC_TraceLine[m]:rms_error"]),
                                              float(row["CC_TraceLine[rad]:rms_error"]))
    by_kp = sorted(rows, key=lambda r: float(r["CC_TraceLine.kp"]))
    errors = [float(r["objective"]) for r in by_kp]
    assert errors == sorted(errors, reverse=True)
    assert (tmp_path / "objective.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_failing_run_is_recorded_and_the_sweep_goes_on(engine: RayEngine, tmp_path: Path) -> None:
    # a negative line speed passes the schema (trajectories are free-form) and fails to build
    setup = prepare_sweep(
        TRACE_LINE, ["CC_TraceLine.trajectory.speed=0.1,-1,0.2"], duration_s=0.5,
        objective="tasks.CC_TraceLine.by_unit.m.max_error",
    )
    summary = run_sweep(setup, engine, tmp_path)
    rows = {int(row["run"]): row for row in _rows(tmp_path)}
    assert set(rows) == {0, 1, 2}
    assert "speed" in rows[1]["error"] and rows[1]["objective"] == ""
    for index in (0, 2):
        assert rows[index]["error"] == ""
        assert float(rows[index]["objective"]) == float(rows[index]["CC_TraceLine[m]:max_error"])
    assert summary["failed"] == 1 and summary["runs"] == 3
    assert summary["best"]["params"]["CC_TraceLine.trajectory.speed"] in (0.1, 0.2)


def test_ctrl_c_keeps_the_rows_and_resume_runs_the_rest(
    engine: RayEngine, tmp_path: Path
) -> None:
    setup = prepare_sweep(TRACE_LINE, ["CC_TraceLine.kp=1:30:6"], duration_s=0.3)

    def interrupt_after_two(progress: SweepProgress, _row: ResultRow) -> None:
        if progress.done == 2:
            raise KeyboardInterrupt

    first = run_sweep(setup, engine, tmp_path, on_row=interrupt_after_two)
    kept = {int(row["run"]) for row in _rows(tmp_path)}
    assert first["interrupted"] and first["runs"] == 2 and len(kept) == 2
    with pytest.raises(ValueError, match="already holds a sweep"):
        run_sweep(setup, engine, tmp_path)
    seen: list[int] = []
    second = run_sweep(setup, engine, tmp_path, resume=True,
                       on_row=lambda _p, row: seen.append(row.index))
    assert sorted(seen) == sorted(set(range(6)) - kept)  # only what was missing
    assert sorted(int(row["run"]) for row in _rows(tmp_path)) == list(range(6))
    assert not second["interrupted"] and second["runs"] == 6
    other = prepare_sweep(TRACE_LINE, ["CC_TraceLine.kp=1:30:5"], duration_s=0.3)
    with pytest.raises(ValueError, match="differs"):
        run_sweep(other, engine, tmp_path, resume=True)
    best = second["best"]
    assert math.isfinite(best["objective"])
