"""Benchmarks of real applications and of growth (cases of ``itasc-studio bench``).

* ``laser_tracing/<solver>``, ``laser_tracing_uncertain/<solver>``: the manual's
  laser-tracing application (two Pandas, four laser CCs, two posture CCs, joint limits; the
  second with the barrel's two uncertainty coordinates and an EKF), run with its skills and
  measured while *both* laser tasks trace (after the event ``e_next`` and their 0.5 s
  activation ramps). The timed call is ``app.tick()``; the skills' step between ticks is
  not timed.
* ``pandas_<N>/<solver>`` for N = 1, 2, 4, 8 (:func:`pandas_project`): N Pandas side by
  side, each with a frame task on two priority levels (level 1 the tool's position along a
  moving line, level 2 its orientation) and a posture task (level 3), and the joint limits
  as velocity bounds (the QP solvers). The entry of ``pandas_8/<solver>`` also gives
  ``growth_exponent``, the slope ``k`` of the least-squares fit ``log t = k log N + c``
  over the four sizes (1 = linear growth), and ``ratio_over_pandas_1``.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from studio.application import Application
from studio.project.build import build_application
from studio.project.io import open_project
from studio.project.schema import ProjectSpec
from studio.skills.project import ProjectSkills, load_project_skills

__all__ = [
    "APPLICATION_PROJECTS",
    "SCALE_SIZES",
    "SCALE_SOLVERS",
    "application_cases",
    "growth_exponent",
    "pandas_application",
    "pandas_project",
    "scale_cases",
    "timed_ticks",
]

#: the projects measured while their skills run (with the projects' own solver)
APPLICATION_PROJECTS = ("laser_tracing", "laser_tracing_uncertain")
#: numbers of Pandas of the scale family
SCALE_SIZES = (1, 2, 4, 8)
SCALE_SOLVERS = ("wdls", "weighted_qp", "cascade_qp")
#: the start of trace_line's Panda: the tool 5 cm above the line's first end
PANDA_Q = [-0.08197, -0.39602, -0.25369, -2.41234, -0.10797, 2.02545, 0.51619]
PANDA_JOINTS = [f"panda_joint{i}" for i in range(1, 8)]
SPACING = 1.2  # [m] between two Pandas (along y)


def timed_ticks(app: Application, session: ProjectSkills | None, ticks: int) -> np.ndarray:
    """``ticks`` timed calls of ``app.tick()`` [µs], the skills stepped between them."""
    samples = np.empty(ticks)
    perf_counter_ns = time.perf_counter_ns
    tick = app.tick
    for i in range(ticks):
        started = perf_counter_ns()
        tick()
        samples[i] = perf_counter_ns() - started
        if session is not None:
            session.supervisor.step(app.time)
    samples /= 1e3
    return samples


def _summary(samples: np.ndarray) -> dict[str, float]:
    return {
        "tick_us_median": float(np.median(samples)),
        "tick_us_p99": float(np.percentile(samples, 99)),
        "samples": float(len(samples)),
    }


def bench_application(
    project_dir: Path, *, ticks: int, warmup: int = 250
) -> tuple[dict[str, float], str]:
    """The project's tick with its skills, while every laser task is on (``e_next`` sent
    after ``warmup`` ticks, then 300 ticks for the activation ramps); the figures and the
    name of the solver type."""
    app = open_project(project_dir)
    assert app.solver is not None
    supervisor = load_project_skills(project_dir, app)
    session = ProjectSkills(app, supervisor) if supervisor is not None else None
    if session is not None:
        session.start()
    timed_ticks(app, session, warmup)
    if session is not None:
        session.post_event("e_next", "bench")
    timed_ticks(app, session, 300)
    summary = _summary(timed_ticks(app, session, ticks))
    if session is not None:
        summary["active_ccs"] = float(sum(cc.wy_global > 0 for cc in app.ccs.values()))
        session.stop()
    return summary, type(app.solver).name


def application_cases(projects: Path, *, quick: bool = False) -> dict[str, dict[str, float]]:
    """``<project>/<solver>`` for each of :data:`APPLICATION_PROJECTS`."""
    cases: dict[str, dict[str, float]] = {}
    for name in APPLICATION_PROJECTS:
        directory = projects / name
        entry, solver = bench_application(
            directory, ticks=200 if quick else 2000, warmup=50 if quick else 250
        )
        cases[f"{name}/{solver}"] = entry
    return cases


def pandas_project(n: int, solver: str = "weighted_qp") -> dict[str, Any]:
    """The project (as the data of ``project.yaml``) of ``n`` Pandas.

    Panda ``i`` stands at ``y = 1.2 (i − 1)`` m with a table in front of it (trace_line's
    layout). Its CCs, on a Cartesian VKC from its tool to the table top: ``CC_Position_i``
    (priority 1, outputs x, y, z: the tool goes back and forth along trace_line's 30 cm
    line, 0.1 m/s, kp 10/s), ``CC_Orientation_i`` (priority 2, rx, ry, rz held where they
    start) and ``CC_Posture_i`` (priority 3, the seven joints held, weight 0.01, kp 1/s);
    the solver keeps the joint limits (margin 0.02 rad, gain 10/s).
    """
    if n < 1:
        raise ValueError(f"the number of Pandas must be at least 1, got {n}")
    data: dict[str, Any] = {
        "format": 1,
        "name": f"pandas_{n}",
        "rate_hz": 500.0,
        "robots": [],
        "objects": [],
        "object_frames": [],
        "virtual_kinematic_chains": [],
        "constraint_controllers": [],
        "solver": {
            "name": "Solver",
            "type": solver,
            "joint_limits": {"margin": 0.02, "gain": 10.0},
        },
    }
    for i in range(1, n + 1):
        _add_panda(data, i)
    return data


def _add_panda(data: dict[str, Any], i: int) -> None:
    """Panda ``i`` of :func:`pandas_project`: its robot, table, frames, VKC and CCs."""
    y = SPACING * (i - 1)
    robot, table = f"Panda_{i}", f"Table_{i}"
    tool, top, vkc = f"tool_{i}", f"top_{i}", f"VKC_Frame_{i}"
    data["robots"].append(
        {"name": robot, "model": "panda", "base": {"xyz": [0.0, y, 0.0]}, "q": PANDA_Q}
    )
    data["objects"].append(
        {
            "name": table,
            "model": "table",
            "base": {"xyz": [0.4, y, 0.0]},
            "parameters": {"size": [0.6, 0.8], "height": 0.3},
        }
    )
    data["object_frames"] += [
        {"name": tool, "body": robot, "segment": "panda_hand_tcp"},
        {"name": top, "body": table, "segment": "top"},
    ]
    data["virtual_kinematic_chains"].append(
        {"name": vkc, "o1": tool, "o2": top, "chain": "cartesian"}
    )
    line = {
        "type": "line",
        "start": [0.0, -0.15, 0.05],
        "end": [0.0, 0.15, 0.05],
        "speed": 0.1,
        "repeat": "back_and_forth",
    }
    data["constraint_controllers"] += [
        {"name": f"CC_Position_{i}", "vkc": vkc, "priority": 1, "outputs": ["x", "y", "z"],
         "kp": 10.0, "active": True, "trajectory": line},
        {"name": f"CC_Orientation_{i}", "vkc": vkc, "priority": 2,
         "outputs": ["rx", "ry", "rz"], "kp": 10.0, "active": True},
        {"name": f"CC_Posture_{i}", "priority": 3,
         "outputs": [f"{robot}.{joint}" for joint in PANDA_JOINTS],
         "kp": 1.0, "weights": 0.01, "active": True},
    ]


def pandas_application(n: int, solver: str = "weighted_qp") -> Application:
    """The configured application of :func:`pandas_project`."""
    return build_application(ProjectSpec.model_validate(pandas_project(n, solver)))


def growth_exponent(sizes: tuple[int, ...], times: list[float]) -> float:
    """The slope ``k`` of the least-squares line ``log t = k log N + c``."""
    slope, _ = np.polyfit(np.log(np.asarray(sizes, dtype=float)), np.log(times), 1)
    return float(slope)


def scale_cases(*, quick: bool = False) -> dict[str, dict[str, float]]:
    """``pandas_<N>/<solver>`` for every size and solver, with the growth in N.

    The sizes of one solver are measured in turns (rounds of 50 ticks of each size, one
    after the other), so that a burst of load on a shared machine falls on every size
    alike instead of on one of them: the growth is a ratio within one run.
    """
    cases: dict[str, dict[str, float]] = {}
    rounds = 2 if quick else 20
    for solver in SCALE_SOLVERS:
        apps = [pandas_application(n, solver) for n in SCALE_SIZES]
        for app in apps:
            timed_ticks(app, None, 30 if quick else 200)
        samples: list[list[np.ndarray]] = [[] for _ in apps]
        for _ in range(rounds):
            for app, collected in zip(apps, samples, strict=True):
                collected.append(timed_ticks(app, None, 50))
        medians: list[float] = []
        for n, collected in zip(SCALE_SIZES, samples, strict=True):
            entry = _summary(np.concatenate(collected))
            medians.append(entry["tick_us_median"])
            cases[f"pandas_{n}/{solver}"] = entry
        last = cases[f"pandas_{SCALE_SIZES[-1]}/{solver}"]
        last["growth_exponent"] = growth_exponent(SCALE_SIZES, medians)
        last["ratio_over_pandas_1"] = medians[-1] / medians[0]
    return cases
