"""The laser-tracing application round-trips through task packages: each of its tasks
exports (a laser task: VKC, CCs and its task FSM, which touches only its own task; a
posture: its CC on the joints of the role robot), and a copy of the project whose every
task is imported from those packages runs exactly like it."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import pytest
import yaml

from studio.project.io import load_project, open_project
from studio.project.task_io import export_task, import_task
from studio.run import run_application
from studio.skills.project import load_project_skills

LASER = Path(__file__).parents[3] / "projects" / "laser_tracing"
#: task name → (its VKC or CC in the project, the FSM file, the roles' binding)
TASKS: dict[str, tuple[str, str | None, dict[str, str]]] = {
    "LaserOnTable": ("VKC_LaserOnTable", "trace_on_table.yaml",
                     {"o1": "table_top", "o2": "laser_left"}),
    "LaserOnBarrel": ("VKC_LaserOnBarrel", "trace_on_barrel.yaml",
                      {"o1": "barrel_axis", "o2": "laser_right"}),
    "PostureLeft": ("CC_PostureLeft", None, {"robot": "LeftArm"}),
    "PostureRight": ("CC_PostureRight", None, {"robot": "RightArm"}),
}
DURATION = 7.0  # both composite states with a trace (e_next at 2 s), then HoldStill


def _run(project: Path) -> dict[str, Any]:
    app = open_project(project)
    skills = load_project_skills(project, app)
    return run_application(app, DURATION, skills=skills, events=[(2.0, "e_next")]).report


def _rebuilt(tmp_path: Path) -> tuple[Path, dict[str, str]]:
    """A copy of laser_tracing whose every task comes from a package exported from it, and
    the CC names of the original → of the copy."""
    original = tmp_path / "laser_tracing"
    shutil.copytree(LASER, original)
    packages = {
        task: export_task(original, vkc, tmp_path / f"{task}.zip").path
        for task, (vkc, _, _) in TASKS.items()
    }
    copy = tmp_path / "rebuilt"
    shutil.copytree(LASER, copy)
    spec = load_project(copy)
    exported = {address for address, _, _ in TASKS.values()}
    kept = spec.model_copy(update={
        "virtual_kinematic_chains": [
            v for v in spec.virtual_kinematic_chains if v.name not in exported
        ],
        "constraint_controllers": [
            c for c in spec.constraint_controllers
            if c.vkc not in exported and c.name not in exported
        ],
    })
    assert not kept.virtual_kinematic_chains and not kept.constraint_controllers
    (copy / "project.yaml").write_text(
        yaml.safe_dump(kept.model_dump(mode="json", exclude_none=True), sort_keys=False)
    )
    for _, fsm, _ in TASKS.values():
        if fsm is not None:
            (copy / "skills" / "tasks" / fsm).unlink()
    # an import checks the whole project, skills included: the composite task fades
    # CC_PostureLeft/Right, so it waits outside until the postures are imported; its
    # monitor watches CC_LaserOnTable, so it waits until both laser tasks are (whose task
    # FSMs need the composite task's events)
    composite = copy / "skills" / "composite_task.yaml"
    text = composite.read_text()
    composite.unlink()
    postures = [task for task, (_, fsm, _) in TASKS.items() if fsm is None]
    lasers = [task for task in TASKS if task not in postures]
    for task in postures:
        import_task(copy, packages[task], task, TASKS[task][2])
    document = yaml.safe_load(text)
    document.pop("monitors")
    composite.write_text(yaml.safe_dump(document, sort_keys=False))
    for task in lasers:
        import_task(copy, packages[task], task, TASKS[task][2])
    composite.write_text(text)
    app = open_project(copy)
    renamed = {}
    for name in open_project(original).ccs:
        matches = [c for c in app.ccs if c == name or c.endswith("_" + name)]
        assert len(matches) == 1, (name, list(app.ccs))
        renamed[name] = matches[0]
    return copy, renamed


@pytest.mark.slow
def test_every_laser_task_exports(tmp_path: Path) -> None:
    for task, (first, fsm, _) in TASKS.items():
        for address in [first, *(c.name for c in load_project(LASER).constraint_controllers
                                  if c.vkc == first)]:
            export_task(LASER, address, tmp_path / f"{task}-{address}.zip")
        assert (tmp_path / f"{task}-{first}.zip").stat().st_size > 0
        assert fsm is None or (LASER / "skills" / "tasks" / fsm).exists()


@pytest.mark.slow
def test_the_imported_laser_tasks_reproduce_the_run(tmp_path: Path) -> None:
    copy, renamed = _rebuilt(tmp_path)
    original, rebuilt = _run(LASER), _run(copy)
    # an imported task FSM is named after the task (LaserOnTable_TraceOnTable, its events
    # e_LaserOnTable_TraceOnTableConfigured): otherwise every state change is the same, at
    # the same time, from the same trigger
    def unprefixed(entry: dict[str, Any]) -> dict[str, Any]:
        text = json.dumps(entry)
        for task in TASKS:
            text = text.replace(f"{task}_", "")
        result: dict[str, Any] = json.loads(text)
        return result

    assert original["fsm_trace"]
    assert [unprefixed(e) for e in rebuilt["fsm_trace"]] == original["fsm_trace"]
    assert [unprefixed(e) for e in rebuilt["events"]] == original["events"]
    for name, task in original["tasks"].items():
        other = rebuilt["tasks"][renamed[name]]
        assert other["active_s"] == pytest.approx(task["active_s"], abs=1e-12)
        for output, errors in task["outputs"].items():
            for figure in ("rms_error", "max_error", "final_error"):
                assert other["outputs"][output][figure] == pytest.approx(
                    errors[figure], abs=1e-9
                ), (name, output, figure)
