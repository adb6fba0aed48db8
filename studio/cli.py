"""The ``itasc-studio`` command line."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from studio.application import SOLVERS
from studio.cli_arguments import event_argument, positive_float
from studio.project import commands as project_commands
from studio.project.errors import ProjectValidationError
from studio.project.io import ProjectError, build_application, load_project
from studio.sweep import cli as sweep_commands

DEFAULT_PROJECT = Path(__file__).resolve().parent.parent / "projects" / "trace_line"


def _command_run(args: argparse.Namespace) -> int:
    from studio.run import format_summary, run_application, terminal_progress, write_series
    from studio.skills.errors import SkillError
    from studio.skills.project import load_project_skills

    project_dir = Path(args.project)
    spec = load_project(project_dir)
    app = build_application(spec, project_dir, rate_hz=args.rate, solver=args.solver)
    show_progress = args.duration * app.rate_hz >= 5000 and not args.quiet
    try:
        supervisor = load_project_skills(project_dir, app, folder=getattr(spec, "skills", None))
        result = run_application(
            app,
            args.duration,
            project_name=spec.name,
            series_rate_hz=args.series_rate if args.series else None,
            progress=terminal_progress() if show_progress else None,
            skills=supervisor,
            events=args.event,
        )
    except SkillError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    if args.out:
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(result.report, indent=2) + "\n", encoding="utf-8")
    if args.series:
        write_series(Path(args.series), result)
    print(format_summary(result.report))
    if args.out:
        print(f"report written to {args.out}")
    return 0 if result.report["finite"] else 1


def _command_bench(args: argparse.Namespace) -> int:
    if args.live:  # the real-time benchmark belongs to the back end (`bench-live`)
        project = args.project or str(DEFAULT_PROJECT)
        live = ["bench-live", project, "--duration", str(args.duration)]
        live += ["--rate", str(args.rate)] if args.rate else []
        live += ["--realtime"] if args.realtime else []
        live += ["--loop", args.loop]
        return main([*live, *(["--json", args.json] if args.json else [])])
    from studio.bench import format_benchmarks, run_benchmarks

    results = run_benchmarks(quick=args.quick)
    print(format_benchmarks(results))
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")
        print(f"figures written to {args.json}")
    return 0


#: Modules that add sub-commands to ``itasc-studio`` through ``register(subparsers)``: the
#: web back end lives outside the engine package and plugs its ``serve`` command in here.
COMMAND_MODULES: tuple[str, ...] = ("backend.cli",)


def _command_robots(args: argparse.Namespace) -> int:
    from studio.robots.entries import catalogue, format_catalogue

    entries = catalogue()
    if args.json:
        print(json.dumps([e.as_dict() for e in entries], indent=2))
    else:
        print(format_catalogue(entries))
    return 0


def _register_extensions(commands: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    import importlib

    for module_name in COMMAND_MODULES:
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as error:
            if error.name != module_name:
                raise
            continue
        module.register(commands)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``itasc-studio`` and its sub-commands."""
    parser = argparse.ArgumentParser(
        prog="itasc-studio",
        description="iTaSC Studio: instantaneous Task Specification using Constraints.",
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = commands.add_parser(
        "run",
        help="run a project headless, faster than real time, and report",
        description="Run a project headless, faster than real time, print a summary and "
        "optionally write a JSON report and a CSV time series.",
    )
    run.add_argument("project", nargs="?", default=str(DEFAULT_PROJECT), metavar="PROJECT_DIR")
    run.add_argument("--duration", type=positive_float, default=10.0, metavar="S",
                     help="simulated time [s] (default 10)")
    run.add_argument("--rate", type=positive_float, default=None, metavar="HZ",
                     help="control rate [Hz] (default: the project's, usually 500)")
    run.add_argument("--out", metavar="F.json", help="write the JSON report here")
    run.add_argument("--series", metavar="F.csv", help="write a time series (CSV) here")
    run.add_argument("--series-rate", type=positive_float, default=100.0, metavar="HZ",
                     help="sampling rate of the time series (default 100 Hz)")
    run.add_argument("--solver", default=None, metavar="NAME",
                     help=f"solver instead of the project's ({', '.join(SOLVERS)})")
    run.add_argument("--quiet", action="store_true", help="no progress output")
    run.add_argument("--event", type=event_argument, action="append", default=[], metavar="T:NAME",
                     help="send the event NAME to the project's skills at time T [s] "
                     "(repeatable), e.g. --event 3:e_next")
    run.set_defaults(handler=_command_run)

    bench = commands.add_parser(
        "bench",
        help="measure tick and solver times",
        description="Measure the median and p99 time of the control tick and the solver.",
    )
    bench.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    bench.add_argument("--quick", action="store_true", help="fewer samples (for smoke tests)")
    bench.add_argument(
        "--live",
        action="store_true",
        help="real-time run behind the web server with 3 WebSocket clients and the 3D view "
        "(the same as `itasc-studio bench-live`)",
    )
    bench.add_argument("--project", metavar="PROJECT_DIR", help="project of --live")
    bench.add_argument("--duration", type=positive_float, default=60.0, metavar="S",
                       help="real time of --live [s] (default 60)")
    bench.add_argument("--rate", type=positive_float, default=None, metavar="HZ",
                       help="control rate of --live [Hz] (default: the project's)")
    bench.add_argument("--realtime", action="store_true",
                       help="--live with real-time scheduling of the control loop (SCHED_FIFO)")
    bench.add_argument("--loop", choices=["process", "thread"], default="process",
                       help="--live: the control loop in its own process (default) or a thread")
    bench.set_defaults(handler=_command_bench)
    robots = commands.add_parser(
        "robots", help="list the robot models of example-robot-data",
        description="List the robot models a project can name in robots[].model: name, "
        "category, DOF, end-effector frame candidates, source URDF (docs/projects.md).",
    )
    robots.add_argument("--json", action="store_true", help="print JSON instead of a table")
    robots.set_defaults(handler=_command_robots)
    project_commands.register(commands)  # validate, schema, export-task, import-task, import-lua
    sweep_commands.register(commands)  # sweep (docs/sweeps.md)
    _register_extensions(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``itasc-studio`` console script."""
    args = build_parser().parse_args(argv)
    try:
        code: int = args.handler(args)
    except ProjectValidationError as error:
        for issue in error.issues:  # file:line:column: message, one per line
            print(issue, file=sys.stderr)
        print(f"error: {error.count} problem{'s' if error.count != 1 else ''} in the project",
              file=sys.stderr)
        return 1
    except ProjectError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    return code


if __name__ == "__main__":
    sys.exit(main())
