"""Intended ends (``end: true``): a state the FSM rests in on purpose. It is read from the
skill file, raises no ``e_done`` (unlike ``final``, so nothing waiting for completion moves
on), silences the editor's "no way out" warning and makes the run report say "done"."""

from __future__ import annotations

from conftest import Factory, run_until

from studio.run_output import format_summary
from studio.skills import RecordingContext, StateMachine
from studio.skills.files import read_skill_file
from studio.skills.skill_checks import check_model
from studio.skills.skill_model import SkillModel, machine_from_data, machine_to_data

COMPOSITE = """\
format: 1
kind: composite_task
name: behave
states:
  - name: Work
    transitions:
      - {after: 1.0, target: Rest}
  - name: Rest
    end: true
"""


def _composite(text: str = COMPOSITE) -> StateMachine:
    machine, issues = read_skill_file("composite_task.yaml", "composite_task", text=text)
    assert issues == [] and machine is not None
    return machine


def test_the_reader_takes_end_as_a_boolean() -> None:
    machine = _composite()
    assert machine.states["Rest"].end and not machine.states["Rest"].final
    assert not machine.states["Work"].end
    _, issues = read_skill_file(
        "composite_task.yaml", "composite_task", text=COMPOSITE.replace("end: true", "end: 3"))
    assert issues and "end" in issues[0].message


def test_an_intended_end_raises_no_e_done_and_reports_done(
        running: Factory, ctx: RecordingContext) -> None:
    supervisor = running(_composite())
    assert supervisor.skill_ends() == {"itasc": {"state": "Work", "done": False}}
    run_until(supervisor, ctx, 2.0)
    assert supervisor.active_states()["itasc"] == ["Running", "Rest"]
    assert supervisor.skill_ends() == {"itasc": {"state": "Rest", "done": True}}
    assert not [e for e in supervisor.events if e.name == "e_done" and "Rest" in e.source]


def test_a_final_state_is_done_too_and_lifecycle_states_are_not_skill_states(
        running: Factory, ctx: RecordingContext) -> None:
    final = COMPOSITE.replace("end: true", "final: true")
    supervisor = running(_composite(final))
    run_until(supervisor, ctx, 2.0)
    assert supervisor.skill_ends() == {"itasc": {"state": "Rest", "done": True}}
    supervisor.stop()
    assert supervisor.skill_ends() == {}  # Stopped is the lifecycle's, not a skill state


def test_the_editor_warns_only_about_dead_ends_not_marked_end() -> None:
    data = {"format": 1, "kind": "composite_task", "name": "behave", "states": [
        {"name": "Work", "transitions": [{"after": 1.0, "target": "Rest"}]},
        {"name": "Rest", "end": True}]}
    machine = machine_from_data("composite_task.yaml", "composite_task", data)
    assert machine.states[1].end
    assert machine_to_data(machine)["states"][1] == {"name": "Rest", "end": True}
    assert check_model(SkillModel(machines=[machine])) == []
    machine.states[1].end = False
    issues = check_model(SkillModel(machines=[machine]))
    assert [(i.severity, i.element.state) for i in issues] == [("warning", "Rest")]
    assert "intended end" in issues[0].message


def test_the_summary_says_done_or_not_an_intended_end() -> None:
    report = {
        "project": "p", "duration_s": 1.0, "rate_hz": 100, "steps": 100, "solver": "s",
        "wall_s": 0.1, "tick_us": {"median": 1.0, "p99": 2.0, "max": 3.0},
        "skills_us": {"median": 1.0, "p99": 1.0, "max": 1.0}, "fsm_trace": [], "events": [],
        "skills_end": {"itasc": {"state": "Rest", "done": True},
                       "TaskA": {"state": "Wait", "done": False}},
        "loop_closure_residual_max": 0.0, "limit_saturations": {"total": 0},
        "joint_limits": True, "tasks": {}, "warnings": [],
    }
    text = format_summary(report)
    assert "skills at the end: itasc Rest (done), TaskA Wait (not an intended end)" in text
