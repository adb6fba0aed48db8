"""Skill files as a model: lossless round trip, comments kept on save, new task files, and
the editor's validation (engine errors located at their element, editor warnings)."""

from __future__ import annotations

import difflib
import shutil
from pathlib import Path

import pytest

from studio.skills.actions import ACTION_KINDS
from studio.skills.catalogue import action_catalogue, event_catalogue, lifecycle_machines
from studio.skills.errors import SkillError
from studio.skills.files import load_skills
from studio.skills.levels import SkillNames
from studio.skills.skill_checks import check_model
from studio.skills.skill_document import SkillDocument
from studio.skills.skill_model import (
    ActionModel,
    MachineModel,
    SkillModel,
    StateModel,
    TransitionModel,
    machine_to_data,
    task_file_name,
)

PROJECT_SKILLS = Path(__file__).resolve().parents[3] / "projects" / "laser_tracing" / "skills"


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    target = tmp_path / "skills"
    shutil.copytree(PROJECT_SKILLS, target)
    return target


def machine(model: SkillModel, name: str) -> MachineModel:
    return next(m for m in model.machines if m.name == name)


def state(m: MachineModel, name: str) -> StateModel:
    return next(s for s in m.states if s.name == name)


def changed_lines(before: str, after: str) -> list[str]:
    return [
        line
        for line in difflib.unified_diff(before.splitlines(), after.splitlines(), lineterm="")
        if line[:1] in "+-" and not line.startswith(("+++", "---"))
    ]


def test_the_model_mirrors_the_files(folder: Path) -> None:
    model = SkillDocument.load(folder).model()
    assert [m.file for m in model.machines] == [
        "composite_task.yaml",
        "tasks/trace_on_barrel.yaml",
        "tasks/trace_on_table.yaml",
    ]
    composite = machine(model, "laser_tracing")
    assert composite.kind == "composite_task" and composite.external_events == ["e_next"]
    first = state(composite, "TraceFigureOnTable")
    assert first.entry == [
        ActionModel(action="send", args={"event": "e_traceCircleOnTable"}),
        ActionModel(action="activate", args={"task": "CC_PostureLeft", "weight": 0.001,
                                             "ramp": 0.5}),
    ]
    assert first.transitions[0] == TransitionModel(after=6.0, target="TraceFigureOnTableAndBarrel")
    assert first.transitions[1].event == "e_next"
    assert composite.monitors[0].raise_ == "e_circleOnTrack"
    table = machine(model, "TraceOnTable")
    assert table.task == "CC_LaserOnTable"
    entry = state(table, "TraceCircleOnTable").entry
    assert entry[0].action == "start_generator"
    assert entry[0].args["trajectory"]["type"] == "circle"
    assert entry[1] == ActionModel(action="activate", args={"ramp": 0.5})
    hold = state(table, "HoldStill").entry
    assert hold == [ActionModel(action="stop_generator"), ActionModel(action="activate")]


def test_an_unchanged_model_writes_nothing(folder: Path) -> None:
    before = {p: p.read_text() for p in folder.rglob("*.yaml")}
    document = SkillDocument.load(folder)
    assert document.save(document.model()) == []
    assert {p: p.read_text() for p in folder.rglob("*.yaml")} == before
    assert not list(folder.rglob("*.bak"))


def test_an_edit_changes_only_its_line_and_keeps_the_comments(folder: Path) -> None:
    path = folder / "composite_task.yaml"
    before = path.read_text()
    document = SkillDocument.load(folder)
    model = document.model()
    state(machine(model, "laser_tracing"), "TraceFigureOnTable").transitions[0].after = 7.5
    written = document.save(model)
    assert written == [path]
    after = path.read_text()
    assert changed_lines(before, after) == [
        "-      - {after: 6.0, target: TraceFigureOnTableAndBarrel}",
        "+      - {after: 7.5, target: TraceFigureOnTableAndBarrel}",
    ]
    assert (folder / "composite_task.yaml.bak").read_text() == before
    # reads back as the model, and the engine loads it
    again = SkillDocument.load(folder).model()
    assert machine_to_data(machine(again, "laser_tracing")) == machine_to_data(
        machine(model, "laser_tracing")
    )
    assert load_skills(folder).composite is not None


def test_renaming_a_state_keeps_its_comments_and_the_references_follow(folder: Path) -> None:
    path = folder / "tasks" / "trace_on_table.yaml"
    document = SkillDocument.load(folder)
    model = document.model()
    table = machine(model, "TraceOnTable")
    state(table, "TraceCircleOnTable").name = "Circle"
    state(table, "Waiting").transitions[0].target = "Circle"
    document.save(model)
    text = path.read_text()
    assert "- name: Circle\n" in text and "TraceCircleOnTable" not in text
    assert "target: Circle}" in text
    # the comments inside the renamed state's entry survive
    assert "# starts at (0.1, 0), where the laser points at the start" in text
    assert "# hand the arm over from its posture task to the laser task in 0.5 s" in text
    assert text.startswith("# The left arm's task FSM")


def test_new_states_transitions_and_actions_are_written_in_the_documented_style(
    folder: Path,
) -> None:
    document = SkillDocument.load(folder)
    model = document.model()
    composite = machine(model, "laser_tracing")
    state(composite, "HoldStill").transitions.append(
        TransitionModel(event="e_next", target="Rest")
    )
    composite.states.append(
        StateModel(
            name="Rest",
            entry=[
                ActionModel(action="send", args={"event": "e_rest"}),
                ActionModel(action="deactivate", args={"task": "CC_LaserOnTable", "ramp": 0.5}),
                ActionModel(action="set_gain", args={"task": "CC_LaserOnTable", "kp": [2.0]}),
            ],
            final=True,
        )
    )
    document.save(model)
    text = (folder / "composite_task.yaml").read_text()
    assert "    transitions:\n      - {event: e_next, target: Rest}\n" in text
    assert (
        "  - name: Rest\n    final: true\n    entry:\n      - send: e_rest\n"
        "      - deactivate: {task: CC_LaserOnTable, ramp: 0.5}\n"
        "      - set_gain: {task: CC_LaserOnTable, kp: 2.0}\n"
    ) in text
    assert load_skills(folder).composite is not None


def test_deleting_a_state_and_a_monitor(folder: Path) -> None:
    document = SkillDocument.load(folder)
    model = document.model()
    composite = machine(model, "laser_tracing")
    composite.monitors.clear()
    middle = state(composite, "TraceFigureOnTableAndBarrel")
    composite.states.remove(middle)
    for transition in state(composite, "TraceFigureOnTable").transitions:
        transition.target = "HoldStill"
    document.save(model)
    text = (folder / "composite_task.yaml").read_text()
    assert "TraceFigureOnTableAndBarrel" not in text.split("format: 1")[1]
    assert "monitors" not in text and "circle_on_track" not in text
    again = machine(SkillDocument.load(folder).model(), "laser_tracing")
    assert [s.name for s in again.states] == ["TraceFigureOnTable", "HoldStill"]


def test_a_new_task_fsm_becomes_a_new_file(folder: Path) -> None:
    document = SkillDocument.load(folder)
    model = document.model()
    name = "LookAround"
    model.machines.append(
        MachineModel(
            file=task_file_name(name),
            kind="task",
            name=name,
            task="CC_PostureLeft",
            states=[
                StateModel(
                    name="Waiting",
                    transitions=[TransitionModel(event="e_holdStill", target="Off")],
                ),
                StateModel(name="Off", entry=[ActionModel(action="deactivate")]),
            ],
        )
    )
    written = document.save(model)
    path = folder / "tasks" / "look_around.yaml"
    assert written == [path]
    skills = load_skills(folder)
    assert [t.name for t in skills.tasks] == ["LookAround", "TraceOnBarrel", "TraceOnTable"]
    text = path.read_text()
    assert "      - deactivate: {}\n" in text
    # "Off" would be false for the engine's YAML 1.1 reader: it is written quoted
    assert "  - name: 'Off'\n" in text and "target: 'Off'}" in text


def test_the_writer_refuses_a_machine_in_the_wrong_file(folder: Path) -> None:
    document = SkillDocument.load(folder)
    model = document.model()
    model.machines[1] = model.machines[1].model_copy(update={"file": "composite_task.yaml"})
    with pytest.raises(SkillError, match="two machines"):
        document.apply(model)
    model = SkillModel(
        machines=[MachineModel(file="composite_task.yaml", kind="task", name="x")]
    )
    with pytest.raises(SkillError, match="composite_task FSM"):
        SkillDocument.load(folder).apply(model)


def test_a_scalar_task_action_keeps_its_spelling(tmp_path: Path) -> None:
    folder = tmp_path / "skills"
    (folder / "tasks").mkdir(parents=True)
    text = (
        "format: 1\nkind: task\nname: T\ntask: CC_A\nstates:\n"
        "  - name: A\n    entry:\n      - activate: CC_B  # scalar spelling\n"
        "    transitions:\n      - {after: 1.0, target: B}\n"
        "  - name: B\n"
    )
    (folder / "tasks" / "t.yaml").write_text(text)
    document = SkillDocument.load(folder)
    model = document.model()
    assert model.machines[0].states[0].entry[0].args == {"task": "CC_B"}
    model.machines[0].states[0].transitions[0].after = 2.0
    document.save(model)
    after = (folder / "tasks" / "t.yaml").read_text()
    assert "      - activate: CC_B  # scalar spelling\n" in after
    assert changed_lines(text, after) == [
        "-      - {after: 1.0, target: B}",
        "+      - {after: 2.0, target: B}",
    ]


# ---------------------------------------------------------------------------- validation
def test_the_project_skills_have_no_issues_their_dead_ends_are_intended(folder: Path) -> None:
    model = SkillDocument.load(folder).model()
    assert check_model(model, folder) == []  # the three HoldStill states are marked end
    for m in model.machines:
        for s in m.states:
            s.end = False
    issues = check_model(model, folder)
    assert issues and all(i.severity == "warning" for i in issues)
    assert {(i.element.machine, i.element.state) for i in issues} == {
        ("composite_task.yaml", "HoldStill"),
        ("tasks/trace_on_barrel.yaml", "HoldStill"),
        ("tasks/trace_on_table.yaml", "HoldStill"),
    }
    assert "has no way out" in issues[0].message


def test_errors_name_the_element_at_fault(folder: Path) -> None:
    model = SkillDocument.load(folder).model()
    composite = machine(model, "laser_tracing")
    state(composite, "TraceFigureOnTable").transitions[1].event = "e_nobody"
    composite.states.append(StateModel(name="Orphan"))
    composite.monitors[0].state = "Nowhere"
    table = machine(model, "TraceOnTable")
    state(table, "HoldStill").entry.append(
        ActionModel(action="set_gain", args={"task": "CC_Unknown", "kp": 1.0})
    )
    names = SkillNames(ccs={"CC_LaserOnTable": ["x", "y"], "CC_PostureLeft": ["q"] * 7,
                            "CC_LaserOnBarrel": ["theta", "h"], "CC_PostureRight": ["q"] * 7})
    issues = check_model(model, folder, names)
    errors = {i.message.split(":")[0]: i for i in issues if i.severity == "error"}
    unknown = next(i for i in issues if "e_nobody" in i.message)
    assert unknown.element.to_dict() == {
        "machine": "composite_task.yaml",
        "state": "TraceFigureOnTable",
        "transition": 1,
        "monitor": None,
    }
    assert unknown.line is not None and unknown.column is not None
    orphan = next(i for i in issues if "'Orphan' is unreachable" in i.message)
    assert orphan.element.state == "Orphan" and orphan.element.transition is None
    monitor = next(i for i in issues if "unknown state 'Nowhere'" in i.message)
    assert monitor.element.monitor == 0
    task = next(i for i in issues if "CC_Unknown" in i.message)
    assert task.element.machine == "tasks/trace_on_table.yaml"
    assert task.element.state == "HoldStill"
    assert errors
    # the editor's warning for the new dead end
    assert any(
        i.severity == "warning" and i.element.state == "Orphan" for i in issues
    )


def test_an_empty_fsm_is_an_error_of_the_machine(tmp_path: Path) -> None:
    model = SkillModel(
        machines=[MachineModel(file="composite_task.yaml", kind="composite_task", name="c")]
    )
    issues = check_model(model, tmp_path / "skills")
    assert [(i.severity, i.element.state) for i in issues] == [("error", None)]
    assert "has no states" in issues[0].message


# ---------------------------------------------------------------------------- catalogue
def test_the_catalogue_comes_from_the_engine(folder: Path) -> None:
    actions = {a["name"]: a for a in action_catalogue()}
    assert list(actions) == list(ACTION_KINDS)
    assert actions["send"]["parameters"] == [
        {"name": "event", "type": "event", "required": True, "default": None}
    ]
    activate = {p["name"]: p for p in actions["activate"]["parameters"]}
    assert activate["weight"] == {"name": "weight", "type": "number", "required": False,
                                  "default": 1.0}
    assert activate["task"]["type"] == "task"
    assert {p["name"]: p["type"] for p in actions["start_generator"]["parameters"]} == {
        "task": "task",
        "trajectory": "trajectory",
    }
    assert {p["name"]: p["required"] for p in actions["set_gain"]["parameters"]} == {
        "task": False,
        "kp": True,
    }
    levels = lifecycle_machines(["TraceOnTable"])
    itasc = next(m for m in levels if m.get("level") == "itasc")
    configuring = next(s for s in itasc["states"] if s["name"] == "Configuring")
    assert configuring["transitions"][0]["when_all"] == ["e_TraceOnTableConfigured"]
    events = event_catalogue(SkillDocument.load(folder).model())
    assert events["external"] == ["e_next"]
    assert "e_TraceOnTableConfigured" in events["per_task"]["TraceOnTable"]
    assert {"event": "e_holdStill", "machine": "laser_tracing", "state": "HoldStill"} in events[
        "sent"
    ]
    assert {"event": "e_next", "machine": "laser_tracing", "state": "TraceFigureOnTable"} in (
        events["listened"]
    )
    assert "e_circleOnTrack" in events["known"]
