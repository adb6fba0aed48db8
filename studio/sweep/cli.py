"""``itasc-studio sweep``: many headless runs of a project on Ray (docs/sweeps.md)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, TextIO

from studio.cli_arguments import event_argument, positive_float
from studio.sweep.paths import ParameterError
from studio.sweep.results import ResultRow
from studio.sweep.runner import SweepProgress, prepare_sweep, run_sweep

__all__ = ["progress_bar", "register"]


def progress_bar(stream: TextIO = sys.stderr) -> Any:
    """An ``on_row`` callback drawing ``[sweep] ####....  12/16 runs  1 failed ...``."""
    interactive = stream.isatty()

    def show(progress: SweepProgress, _row: ResultRow) -> None:
        width = 30
        filled = width * progress.done // max(1, progress.planned)
        rate = progress.done / progress.wall_s if progress.wall_s > 0 else 0.0
        best = f"  best {progress.best.objective:.4g}" if progress.best else ""
        end = "\r" if interactive and progress.done < progress.planned else "\n"
        stream.write(
            f"[sweep] {'#' * filled}{'.' * (width - filled)} {progress.done}/{progress.planned}"
            f" runs  {progress.failed} failed  {rate:.2f} runs/s{best}{end}"
        )
        stream.flush()

    return show


def _saved_arguments(args: argparse.Namespace) -> argparse.Namespace:
    """``--resume DIR``: the sweep saved in DIR/sweep.json (what is given must agree)."""
    saved_file = Path(args.resume) / "sweep.json"
    if not saved_file.is_file():
        raise ParameterError(f"--resume {args.resume}: no sweep.json there (not a sweep folder)")
    saved = json.loads(saved_file.read_text(encoding="utf-8"))
    if args.out is not None and Path(args.out) != Path(args.resume):
        raise ParameterError("--resume DIR continues DIR: give no other --out")
    args.out = args.resume
    args.project = args.project or saved["project"]
    args.param = args.param or saved["params"]
    args.samples = args.samples if args.samples is not None else (saved["samples"] or None)
    args.seed = args.seed if args.seed is not None else saved["seed"]
    args.duration = args.duration if args.duration is not None else saved["duration_s"]
    args.objective = args.objective if args.objective is not None else saved["objective"]
    args.event = args.event or [event_argument(text) for text in saved["events"]]
    return args


def _command_sweep(args: argparse.Namespace) -> int:
    from studio.sweep.engine import RayEngine

    try:
        if args.resume:
            args = _saved_arguments(args)
        if args.out is None or args.project is None:
            raise ParameterError("give PROJECT_DIR and --out DIR (or --resume DIR)")
        setup = prepare_sweep(
            Path(args.project), list(args.param), duration_s=args.duration or 10.0,
            samples=args.samples, seed=args.seed or 0, objective=args.objective,
            events=list(args.event),
        )
    except ParameterError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(f"[sweep] {len(setup.plan.runs)} runs of {setup.base['name']} "
          f"({setup.duration_s:g} s each); starting Ray ...", file=sys.stderr)
    try:
        engine = RayEngine(args.address, args.workers)
    except (RuntimeError, ValueError, ConnectionError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    with engine:
        print(f"[sweep] Ray {engine.address}: {engine.num_cpus} CPUs, {engine.workers} "
              f"workers (started in {engine.start_s:.1f} s)", file=sys.stderr)
        try:
            summary = run_sweep(setup, engine, Path(args.out), resume=bool(args.resume),
                                threshold=args.threshold, on_row=progress_bar())
        except ParameterError as error:
            print(f"error: {error}", file=sys.stderr)
            return 2
    _print_summary(summary, Path(args.out))
    return 130 if summary["interrupted"] else 0


def _print_summary(summary: dict[str, Any], out: Path) -> None:
    print(f"{summary['runs']}/{summary['planned']} runs, {summary['failed']} failed, "
          f"{summary['wall_s']:.1f} s ({summary['runs_per_s']:.2f} runs/s on "
          f"{summary['workers']} workers)")
    print(f"objective: {summary['objective']}")
    best = summary["best"]
    if best is None:
        print("best: none (no run succeeded)")
    else:
        setting = ", ".join(f"{name}={value}" for name, value in best["params"].items())
        print(f"best: {setting}  (objective {best['objective']:.6g})")
    threshold = summary.get("threshold")
    if threshold:
        print(f"{threshold['passed']} of {threshold['of']} runs have objective ≤ "
              f"{threshold['value']:g}")
    if summary["interrupted"]:
        print(f"interrupted: the rows so far are in {out}; --resume {out} runs the rest")
    print(f"results in {out}/results.csv, summary.json, objective.png")


def register(commands: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``sweep`` to the ``itasc-studio`` sub-commands."""

    sweep = commands.add_parser(
        "sweep",
        help="many headless runs of a project over parameter values, on Ray",
        description="Run a project headless for every setting of the given parameters "
        "(a grid of lists and ranges, crossed with random draws) on Ray; write "
        "DIR/results.csv, DIR/summary.json and DIR/objective.png (docs/sweeps.md).",
    )
    sweep.add_argument("project", nargs="?", metavar="PROJECT_DIR")
    sweep.add_argument("--param", action="append", default=[], metavar="NAME=VALUES",
                       help="a project value and its values: 1,3,10 | lo:hi:n[:log] | "
                       "normal(mu,sigma) | uniform(lo,hi) (repeatable), e.g. "
                       "CC_TraceLine.kp=1,3,10")
    sweep.add_argument("--samples", type=int, default=None, metavar="N",
                       help="draws of the normal/uniform parameters")
    sweep.add_argument("--seed", type=int, default=None, metavar="S",
                       help="seed of the draws (default 0)")
    sweep.add_argument("--duration", type=positive_float, default=None, metavar="S",
                       help="simulated time of each run [s] (default 10)")
    sweep.add_argument("--objective", default=None, metavar="EXPR",
                       help="the number to minimise, over the run report's fields, e.g. "
                       "'max(tasks.*.by_unit.m.rms_error)' (default: worst rms_error of the "
                       "top-priority CCs with penalties)")
    sweep.add_argument("--threshold", type=float, default=None, metavar="X",
                       help="also count the runs whose objective is ≤ X")
    sweep.add_argument("--event", type=event_argument, action="append", default=[],
                       metavar="T:NAME",
                       help="send the event NAME to the skills at time T [s] in every run")
    sweep.add_argument("--out", default=None, metavar="DIR", help="folder of the results")
    sweep.add_argument("--address", default=None, metavar="ADDR",
                       help="a Ray cluster's address (default: start a local Ray)")
    sweep.add_argument("--workers", type=int, default=None, metavar="N",
                       help="runs at a time (default: the CPUs Ray has)")
    sweep.add_argument("--resume", default=None, metavar="DIR",
                       help="continue the sweep in DIR: run only the missing rows")
    sweep.set_defaults(handler=_command_sweep)
