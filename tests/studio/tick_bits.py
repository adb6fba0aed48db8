"""Bit-for-bit check of the control tick against another version of the code (a tool, not a
test: pytest does not collect it).

A change that only removes overhead around the tick's arithmetic must leave every bit of
its results as it was: the weighted QP of trace_line and laser_tracing is stiff (condition
about 1e12), so one ULP in a VKC's ``H`` moves the trajectory by about 3e-5 and
tests/studio/test_tick_reference.py (1e-12) fails. This tool runs 2000 ticks of each case
of :data:`CASES` (laser_tracing with its skills, ``e_next`` sent after 250 ticks as
``itasc-studio bench`` does) and records, per tick, ``q``, the applied ``q̇``, every level's
``A``, ``ẏ°d``, ``Wy`` (and range bounds) and every VKC's ``χf`` and ``H``. ``check``
compares them with ``np.array_equal`` against a recording.

Record with the old code (e.g. ``git archive main studio | tar -x -C /tmp/old``), check
with the new, both outside the repository::

    PYTHONPATH=/tmp/old .venv/bin/python tests/studio/tick_bits.py record /tmp/old.npz
    .venv/bin/python tests/studio/tick_bits.py check /tmp/old.npz
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from studio.application import Application
from studio.project.io import open_project
from studio.skills.project import ProjectSkills, load_project_skills

PROJECTS = Path(__file__).resolve().parents[2] / "projects"
#: case -> (project, solver or None for the project's own)
CASES: dict[str, tuple[str, str | None]] = {
    "trace_line_wdls": ("trace_line", "wdls"),
    "trace_line_weighted_qp": ("trace_line", "weighted_qp"),
    "laser_tracing": ("laser_tracing", None),
    "keep_distance_wdls": ("keep_distance", "wdls"),
    "keep_distance_weighted_qp": ("keep_distance", "weighted_qp"),
    "keep_distance_cascade_qp": ("keep_distance", "cascade_qp"),
}
TICKS = 2000


def level_values(app: Application) -> np.ndarray:
    """Every level's ``A``, ``ẏ°d``, ``Wy`` and range bounds, in one vector."""
    parts: list[np.ndarray] = []
    for level in app.levels:
        parts += [level.A.ravel(), level.ydot.ravel(), level.wy.ravel()]
        for bound in (level.ydot_min, level.ydot_max):
            if bound is not None:
                parts.append(np.asarray(bound).ravel())
    return np.concatenate(parts)


def run(case: str) -> dict[str, np.ndarray]:
    """The per-tick arrays of ``case``: ``q``, ``qdot``, ``levels``, ``vkc``."""
    project, solver = CASES[case]
    directory = PROJECTS / project
    app = open_project(directory, solver=solver)
    supervisor = load_project_skills(directory, app)
    session = ProjectSkills(app, supervisor) if supervisor is not None else None
    if session is not None:
        session.start()
    rows: dict[str, list[np.ndarray]] = {"q": [], "qdot": [], "levels": [], "vkc": []}
    for step in range(TICKS):
        if step == 250 and session is not None:
            session.post_event("e_next", "tick_bits")
        qdot = app.tick()
        assert app.robots is not None
        rows["q"].append(app.robots.q.copy())
        rows["qdot"].append(np.array(qdot, copy=True))
        rows["levels"].append(level_values(app))
        vkcs = list(app.vkcs.values())
        rows["vkc"].append(np.concatenate(
            [v.feature_coordinates for v in vkcs] + [v.H.ravel() for v in vkcs]))
        if session is not None:
            session.forward_driver_faults()
            session.supervisor.step(app.time)
    if session is not None:
        session.stop()
    return {name: np.array(values) for name, values in rows.items()}


def main(arguments: list[str]) -> int:
    """``record FILE`` or ``check FILE``; 0 when every array is equal (check)."""
    if len(arguments) != 2 or arguments[0] not in ("record", "check"):
        print(__doc__)
        return 2
    mode, path = arguments
    results = {f"{case}:{name}": values
               for case in CASES for name, values in run(case).items()}
    if mode == "record":
        np.savez(path, **results)  # type: ignore[arg-type]
        print(f"recorded {len(results)} arrays into {path}")
        return 0
    recorded = np.load(path)
    different = [key for key, values in results.items()
                 if not np.array_equal(recorded[key], values)]
    for key in different:
        print(f"DIFFERENT: {key}")
    print(f"{len(results) - len(different)} of {len(results)} arrays bit-identical "
          f"({TICKS} ticks per case)")
    return 1 if different else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
