"""What a tick costs when it runs on a schedule instead of back to back (no web side at all).

Run with ``.venv/bin/python benchmarks/bench_paced_tick.py [PROJECT] [--ticks N]``
(default laser_tracing with its skills, all its laser tasks on). For each period it builds
the application afresh (so every run covers the same simulated time), ticks it once per
period, spinning through the gap holding the CPU (no sleep, no other thread), and prints
the median and mean CPU time of a tick (``time.thread_time``). "back to back" is the
headless figure of ``itasc-studio bench``.

On the shared 2-core VM of this project the cost grows with the gap even though the thread
never sleeps: the tick's data and code are evicted from the caches while it waits, by the
machine's other work. That is why the live tick (``bench --live``) is compared with the
*paced* reference and not only with back-to-back ticks (docs/backend.md, "Real time").
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from pathlib import Path

from studio.project.io import open_project
from studio.skills.project import ProjectSkills, load_project_skills

PROJECTS = Path(__file__).resolve().parents[1] / "projects"
#: The gaps measured [s] (0: back to back).
PERIODS_S = (0.0, 0.001, 0.002, 0.004, 0.008)


def _stepper(project_dir: Path) -> Callable[[], object]:
    """One control step of the project (its skills tick the application), warmed up and
    with every laser task on (``e_next`` after 250 ticks, 300 more for the ramps)."""
    app = open_project(project_dir)
    supervisor = load_project_skills(project_dir, app)
    skills = ProjectSkills(app, supervisor) if supervisor is not None else None
    step: Callable[[], object] = skills.tick if skills is not None else app.tick
    if skills is not None:
        skills.start()
    for _ in range(250):
        step()
    if skills is not None:
        skills.post_event("e_next", "bench")
    for _ in range(300):
        step()
    return step


def paced_cpu_us(step: Callable[[], object], period_s: float, ticks: int) -> list[float]:
    """CPU time [µs] of ``ticks`` steps, one every ``period_s`` (spinning in between)."""
    samples: list[float] = []
    clock, cpu = time.perf_counter, time.thread_time
    slot = clock()
    for _ in range(ticks):
        while clock() < slot:
            pass
        started = cpu()
        step()
        samples.append(1e6 * (cpu() - started))
        slot += period_s
    return samples


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("project", nargs="?", default="laser_tracing")
    parser.add_argument("--ticks", type=int, default=1000)
    args = parser.parse_args()
    for period in PERIODS_S:
        samples = paced_cpu_us(_stepper(PROJECTS / args.project), period, args.ticks)
        label = "back to back" if period == 0.0 else f"every {1e3 * period:.0f} ms"
        print(f"{label:>13}: tick CPU median {statistics.median(samples):7.1f} µs, "
              f"mean {statistics.fmean(samples):7.1f} µs")


if __name__ == "__main__":
    main()
