"""A whole sweep: check everything first, run on Ray, stream the rows, summarise.

:func:`prepare_sweep` does every check that can fail before a run starts (the project, the
parameter names and values, the objective, the events) and packs the project folder;
:func:`run_sweep` runs what is not yet in ``DIR/results.csv`` on a :class:`RayEngine`,
appends each row as it arrives, and writes ``summary.json`` and the plot at the end, also
after Ctrl-C (the rows so far are kept; ``--resume DIR`` runs the rest).
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from studio.project.io import build_application, load_project
from studio.project.schema import ProjectSpec
from studio.sweep.engine import RayEngine
from studio.sweep.objective import DEFAULT_OBJECTIVE, ObjectiveError, parse_objective
from studio.sweep.paths import ParameterError
from studio.sweep.plan import SweepPlan, make_plan
from studio.sweep.plot import plot_objective
from studio.sweep.results import (
    PLOT_FILE,
    SUMMARY_FILE,
    SWEEP_FILE,
    ResultRow,
    ResultsFile,
    best_row,
    columns,
    row_of,
    write_json,
)
from studio.sweep.worker import ProjectFiles, pack_project, task_labels

__all__ = ["SweepProgress", "SweepSetup", "prepare_sweep", "run_sweep"]


@dataclass(frozen=True)
class SweepSetup:
    """A checked sweep, ready to run."""

    project_dir: Path
    base: dict[str, Any]
    plan: SweepPlan
    project: ProjectFiles
    cc_names: list[str]
    #: the labels of the CCs' figures in results.csv (per unit where a CC mixes m and rad)
    task_labels: list[str]
    duration_s: float
    events: list[tuple[float, str]]
    objective: str | None

    def describe(self) -> dict[str, Any]:
        """What DIR/sweep.json holds (``--resume`` reads it back)."""
        return {
            "project": str(self.project_dir),
            **self.plan.describe(),
            "duration_s": self.duration_s,
            "events": [f"{t:g}:{name}" for t, name in self.events],
            "objective": self.objective,
            "project_digest": self.project.digest,
        }


def _cc_names(spec: ProjectSpec, project_dir: Path) -> list[str]:
    from studio.project.packages import expand_task

    names = [cc.name for cc in spec.constraint_controllers]
    for task in spec.tasks:
        names += [cc.name for cc in expand_task(task, project_dir)[1]]
    return names


def _task_labels(spec: ProjectSpec, project_dir: Path) -> list[str]:
    """The labels of every CC's figures, from the units of its outputs (one build)."""
    app = build_application(spec, project_dir)
    return [label for cc in app.ccs.values() for label in task_labels(cc.name, cc.output_units)]


def prepare_sweep(
    project_dir: Path,
    assignments: list[str],
    *,
    duration_s: float,
    samples: int | None = None,
    seed: int = 0,
    objective: str | None = None,
    events: list[tuple[float, str]] | None = None,
    spec: dict[str, Any] | None = None,
) -> SweepSetup:
    """Check a sweep before any run: the project (or ``spec``, e.g. the studio's draft, with
    the folder's skills), the parameters, the objective.

    Raises:
        ProjectError, ProjectValidationError: the project does not load.
        ParameterError: a parameter, value, objective or duration that cannot be used.
    """
    project_dir = Path(project_dir)
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ParameterError(f"--duration must be a positive number of seconds, got {duration_s}")
    loaded = ProjectSpec.model_validate(spec) if spec is not None else load_project(project_dir)
    base = loaded.model_dump(mode="json")
    plan = make_plan(base, assignments, samples=samples, seed=seed)
    cc_names = _cc_names(loaded, project_dir)
    if objective is not None:
        try:
            parsed = parse_objective(objective)
        except ObjectiveError as error:
            raise ParameterError(f"--objective: {error}") from None
        for keys in parsed.fields:
            if keys[0] == "tasks" and len(keys) > 1 and keys[1] != "*" and keys[1] not in cc_names:
                raise ParameterError(
                    f"--objective: the project has no CC {keys[1]!r} (CCs: {', '.join(cc_names)})"
                )
    try:
        project = pack_project(project_dir)
    except ValueError as error:
        raise ParameterError(str(error)) from None
    return SweepSetup(
        project_dir, base, plan, project, cc_names, _task_labels(loaded, project_dir),
        duration_s, list(events or []), objective
    )


@dataclass
class SweepProgress:
    """Where a running sweep is (passed to ``on_row`` after each row)."""

    planned: int
    done: int = 0
    failed: int = 0
    started: float = field(default_factory=time.perf_counter)
    best: ResultRow | None = None

    @property
    def wall_s(self) -> float:
        """Seconds since the sweep's runs started."""
        return time.perf_counter() - self.started


def _check_folder(out: Path, setup: SweepSetup, resume: bool) -> None:
    saved = out / SWEEP_FILE
    if resume:
        import json

        if not saved.is_file():
            raise ParameterError(f"--resume {out}: no {SWEEP_FILE} there (not a sweep folder)")
        before = json.loads(saved.read_text(encoding="utf-8"))
        now = setup.describe()
        changed = [key for key in now if before.get(key) != now[key]]
        if changed:
            raise ParameterError(
                f"--resume {out}: the sweep differs from the one saved there ({', '.join(changed)})"
            )
    elif (out / "results.csv").is_file():
        raise ParameterError(f"{out} already holds a sweep: --resume {out}, or another --out")
    out.mkdir(parents=True, exist_ok=True)
    write_json(saved, setup.describe())


def run_sweep(
    setup: SweepSetup,
    engine: RayEngine,
    out: Path,
    *,
    resume: bool = False,
    threshold: float | None = None,
    on_row: Callable[[SweepProgress, ResultRow], None] | None = None,
    should_stop: Callable[[], bool] = lambda: False,
) -> dict[str, Any]:
    """Run the sweep's missing runs into ``out``; return (and write) the summary."""
    out = Path(out)
    _check_folder(out, setup, resume)
    plan = setup.plan
    results = ResultsFile(out, columns(plan, setup.task_labels))
    rows = results.read(plan) if resume else {}
    todo = [
        (run.index, plan.spec_of(setup.base, run)) for run in plan.runs if run.index not in rows
    ]
    warm_up_s = engine.warm_up(setup.project, setup.base) if todo else 0.0
    progress = SweepProgress(len(plan.runs), len(rows), sum(not r.ok for r in rows.values()),
                             best=best_row(list(rows.values())))
    new_rows: list[ResultRow] = []
    run_seconds: list[float] = []
    interrupted = False
    outcomes = engine.map(setup.project, todo, setup.duration_s, setup.events, setup.objective,
                          should_stop=should_stop)
    with results.open_for_append() as handle:
        try:
            for outcome in outcomes:
                row = row_of(plan, outcome)
                results.append(handle, row)
                rows[row.index] = row
                new_rows.append(row)
                run_seconds.append(outcome.wall_s)
                progress.done += 1
                progress.failed += not row.ok
                if row.ok and (progress.best is None or row.objective < progress.best.objective):
                    progress.best = row
                if on_row is not None:
                    on_row(progress, row)
        except KeyboardInterrupt:
            interrupted = True
        finally:
            outcomes.close()
    interrupted = interrupted or len(rows) < len(plan.runs)
    summary = _summary(setup, engine, list(rows.values()), new_rows, run_seconds,
                       progress.wall_s, interrupted, threshold)
    summary["warm_up_s"] = warm_up_s
    write_json(out / SUMMARY_FILE, summary)
    ordered = sorted(rows.values(), key=lambda row: row.index)
    plot_objective(plan, ordered, out / PLOT_FILE, f"{setup.base['name']}: {summary['objective']}")
    return summary


def _summary(
    setup: SweepSetup, engine: RayEngine, rows: list[ResultRow], new_rows: list[ResultRow],
    run_seconds: list[float], wall_s: float, interrupted: bool, threshold: float | None,
) -> dict[str, Any]:
    best = best_row(rows)
    ran = len(new_rows)
    summary: dict[str, Any] = {
        "runs": len(rows),
        "planned": len(setup.plan.runs),
        "failed": sum(not row.ok for row in rows),
        "wall_s": wall_s,
        "runs_per_s": ran / wall_s if ran and wall_s > 0 else 0.0,
        "objective": setup.objective or DEFAULT_OBJECTIVE,
        "best": {"params": best.params, "objective": best.objective} if best else None,
        "engine": "ray",
        "ray": engine.info(),
        "workers": engine.workers,
        "ray_start_s": engine.start_s,
        "run_s_mean": statistics.fmean(run_seconds) if run_seconds else 0.0,
        "interrupted": interrupted,
    }
    if ran and not interrupted:
        # the sweep's cost per run beyond the run itself, with `workers` runs at a time
        # (not for an interrupted sweep: its wall time holds the cancelled runs)
        busy = wall_s * min(engine.workers, ran) / ran
        summary["overhead_ms"] = 1000.0 * (busy - summary["run_s_mean"])
    if threshold is not None:
        passed = [row for row in rows if row.ok and row.objective <= threshold]
        summary["threshold"] = {"value": threshold, "passed": len(passed), "of": len(rows)}
    return summary
