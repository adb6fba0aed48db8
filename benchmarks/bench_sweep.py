"""Sweep throughput on Ray: 16 runs of trace_line with 1 worker, then with 2.

Prints, per worker count, the runs per second, the mean time of a run in its worker and
the sweep's overhead per run beyond it (``overhead_ms`` of summary.json: wall time ×
workers / runs − mean run time), then the speed-up. Ray's start-up and the workers'
warm-up are not counted (``ray_start_s``, ``warm_up_s`` are printed apart). Say the
machine's load (``uptime``) with the figures.

Run: ``.venv/bin/python benchmarks/bench_sweep.py [--runs 16] [--duration 2]``.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path
from typing import Any

from studio.sweep.engine import RayEngine
from studio.sweep.runner import prepare_sweep, run_sweep

TRACE_LINE = Path(__file__).resolve().parent.parent / "projects" / "trace_line"


def measure(workers: int, runs: int, duration_s: float) -> dict[str, Any]:
    """One sweep of ``runs`` kp values on a local Ray with ``workers`` CPUs."""
    setup = prepare_sweep(TRACE_LINE, [f"CC_TraceLine.kp=1:30:{runs}"], duration_s=duration_s)
    with RayEngine(workers=workers) as engine, tempfile.TemporaryDirectory() as out:
        summary = run_sweep(setup, engine, Path(out))
    return summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=16)
    parser.add_argument("--duration", type=float, default=2.0)
    parser.add_argument("--json", metavar="FILE")
    args = parser.parse_args()
    figures = {}
    for workers in (1, 2):
        summary = measure(workers, args.runs, args.duration)
        figures[workers] = summary
        print(f"workers {workers}: {summary['runs']} runs in {summary['wall_s']:.2f} s = "
              f"{summary['runs_per_s']:.3f} runs/s; run {1000 * summary['run_s_mean']:.0f} ms, "
              f"overhead {summary['overhead_ms']:.1f} ms/run (Ray start "
              f"{summary['ray_start_s']:.1f} s, warm-up {summary['warm_up_s']:.1f} s)")
    ratio = figures[2]["runs_per_s"] / figures[1]["runs_per_s"]
    print(f"speed-up 2 workers / 1 worker: {ratio:.2f}x  (load: {os.getloadavg()[0]:.2f})")
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=2) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
