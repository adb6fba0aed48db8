"""Timing of the QP priority solvers against pink on the Panda frame-tracking problem.

Run with ``.venv/bin/python benchmarks/bench_qp.py [--quick] [--repeats N]``. The cases and
the problem are those of :func:`studio.solvers.benchmarking.qp_benchmark_cases` (the rows
``itasc-studio bench`` shows); pink is timed only when it is installed (``pip install
-e .[bench]``), with the fastest QP backend qpsolvers has. Each repeat is a fresh run; the
table shows the best median of the repeats (the machine's noise only ever adds time), and
the ratios both of those best medians and within each run (pink / weighted QP from pink's
entry, measured in round-robin rounds with a weighted QP of its own; the cascade and the
weighted QP are timed one after the other, under about the same load). Last, the weighted
QP with its compiled certified tick against the same solver on its NumPy path
(``compiled=False``), alternately in this process (the A/B of studio/solvers/compiled_kkt.py;
the answers are the same bits).
"""

from __future__ import annotations

import argparse
import statistics

from studio.solvers.benchmarking import qp_benchmark_cases, time_solver
from studio.solvers.weighted_qp import WeightedQPSolver


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="300 ticks per case instead of 3000")
    parser.add_argument("--repeats", type=int, default=3, help="runs per case (default 3)")
    args = parser.parse_args()
    best: dict[str, dict[str, float]] = {}
    in_run: dict[str, list[float]] = {"pink": [], "cascade": []}
    for _ in range(max(1, args.repeats)):
        cases = qp_benchmark_cases(quick=args.quick)
        for case, figures in cases.items():
            if case not in best or figures["tick_us_median"] < best[case]["tick_us_median"]:
                best[case] = figures
        in_run["cascade"].append(
            cases["panda_frame/cascade_qp_3"]["ratio_cascade_over_weighted_qp"]
        )
        if "panda_frame/pink" in cases:
            in_run["pink"].append(cases["panda_frame/pink"]["ratio_pink_over_weighted_qp"])
    print(f"{'case':28s} {'tick µs':>9s} {'p99 µs':>9s} {'solve µs':>9s}  notes")
    for case, figures in best.items():
        notes = ", ".join(
            f"{key} = {value:.2f}"
            for key, value in figures.items()
            if key.startswith(("pink_backend", "certified"))
        )
        print(
            f"{case:28s} {figures['tick_us_median']:9.1f} {figures['tick_us_p99']:9.1f} "
            f"{figures['solve_us_median']:9.1f}  {notes}"
        )

    def within_runs(ratios: list[float], worst: float) -> str:
        return f"within each run: median {statistics.median(ratios):.2f}, worst {worst:.2f}"

    weighted = best["panda_frame/weighted_qp"]["tick_us_median"]
    cascade = best["panda_frame/cascade_qp_3"]["tick_us_median"]
    print(
        f"cascade (3 levels) / weighted QP: {cascade / weighted:.2f} of the best medians, "
        f"{within_runs(in_run['cascade'], max(in_run['cascade']))} (target ≤ 2)"
    )
    if "panda_frame/pink" in best:
        pink = best["panda_frame/pink"]["tick_us_median"]
        print(
            f"pink / weighted QP: {pink / weighted:.2f} of the best medians, "
            f"{within_runs(in_run['pink'], min(in_run['pink']))} (target ≥ 4, issue 16)"
        )
    else:
        print("pink is not installed: pip install -e .[bench]")
    compiled_vs_numpy(args.quick, max(1, args.repeats))


def compiled_vs_numpy(quick: bool, rounds: int) -> None:
    """The weighted QP's solve with and without the compiled tick, alternately."""
    ticks, warmup = (300, 50) if quick else (3000, 200)
    figures: dict[bool, list[float]] = {True: [], False: []}
    for _ in range(rounds):
        for compiled in (False, True):
            solver = WeightedQPSolver(compiled=compiled)
            result = time_solver(solver, split=False, ticks=ticks, warmup=warmup)
            figures[compiled].append(result["solve_us_median"])
    numpy_us = statistics.median(figures[False])
    compiled_us = statistics.median(figures[True])
    print(
        f"weighted QP solve, median of {rounds} alternating runs: NumPy path {numpy_us:.1f} µs, "
        f"compiled tick {compiled_us:.1f} µs ({numpy_us / compiled_us:.1f}×)"
    )


if __name__ == "__main__":
    main()
