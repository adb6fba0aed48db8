"""Skill files: loading, the laser-tracing example, and validation with file:line:column."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest
from conftest import DATA

from studio.skills import (
    RecordingContext,
    SkillFileError,
    SkillNames,
    load_skills,
    read_skill_file,
)

LASER = DATA / "laser_tracing"
LASER_NAMES = SkillNames(
    ccs={"CC_LaserOnTable": ["x", "y"], "CC_LaserOnBarrel": ["theta", "h"]},
    features={"VKC_Table.x", "VKC_Table.y", "VKC_Table.d"},
    joints={"Left.panda_joint1"},
)


def write(tmp_path: Path, composite: str | None = None, **tasks: str) -> Path:
    if composite is not None:
        (tmp_path / "composite_task.yaml").write_text(textwrap.dedent(composite).lstrip())
    if tasks:
        (tmp_path / "tasks").mkdir()
        for name, text in tasks.items():
            (tmp_path / "tasks" / f"{name}.yaml").write_text(textwrap.dedent(text).lstrip())
    return tmp_path


def problems(tmp_path: Path, names: SkillNames | None = None) -> list[tuple[str, int, int, str]]:
    with pytest.raises(SkillFileError) as info:
        load_skills(tmp_path, names=names)
    found = []
    for issue in info.value.issues:
        assert issue.pos is not None, issue
        found.append((Path(issue.pos.file).name, issue.pos.line, issue.pos.column, issue.message))
    return found


def has(
    found: list[tuple[str, int, int, str]], file: str, line: int, column: int, text: str
) -> bool:
    return any((a, b, c) == (file, line, column) and text in m for a, b, c, m in found)


# ------------------------------------------------------------------------ laser example
def test_laser_example_visits_every_state_in_20_s() -> None:
    skills = load_skills(LASER, names=LASER_NAMES)
    assert [t.name for t in skills.tasks] == ["TraceOnBarrel", "TraceOnTable"]
    ctx = RecordingContext(signals={("error", "CC_LaserOnTable"): 0.01})
    supervisor = skills.supervisor(ctx, LASER_NAMES)
    supervisor.configure()
    supervisor.start()
    dt = 0.002
    timeline: list[tuple[float, str, float, float]] = []
    for k in range(1, 10_001):
        ctx.now = k * dt
        supervisor.step(ctx.now)
        if k % 250 == 0:  # every 0.5 s
            state = supervisor.active_states()["itasc"][1]
            timeline.append(
                (
                    round(ctx.now, 3),
                    state,
                    ctx.weights.get("CC_LaserOnTable", 0.0),
                    ctx.weights.get("CC_LaserOnBarrel", 0.0),
                )
            )
    visited = [e.target for e in supervisor.trace if e.machine == "itasc" and e.level == "itasc"]
    composite = [s for s in visited if s.startswith(("Trace", "Hold"))]
    assert composite == ["TraceFigureOnTableAndBarrel", "HoldStill"]  # after the initial one
    entered = [
        (e.time, name)
        for e in supervisor.trace
        if e.machine == "itasc"
        for name in e.entered
        if name not in ("Running",)
    ]
    assert [n for _, n in entered if n.startswith(("Trace", "Hold"))] == [
        "TraceFigureOnTable",
        "TraceFigureOnTableAndBarrel",
        "HoldStill",
    ]
    for t, state, table, barrel in timeline:
        if state == "TraceFigureOnTable":
            assert t < 7.0 and table == 1.0 and barrel == 0.0
        elif state == "TraceFigureOnTableAndBarrel":
            assert 7.0 <= t < 15.0 and table == 1.0
            assert barrel == (1.0 if t >= 7.5 else pytest.approx((t - 7.0) / 0.5))
        else:
            assert state == "HoldStill" and t >= 15.0 and table == 1.0 and barrel == 1.0
    starts = ctx.of("start_generator")
    assert [task for task, _ in starts] == ["CC_LaserOnTable", "CC_LaserOnBarrel"]
    assert starts[0][1] is not None and starts[0][1]["type"] == "circle"
    assert starts[0][1]["radius"] == 0.1
    assert ctx.of("stop_generator") == [("CC_LaserOnBarrel",), ("CC_LaserOnTable",)]
    holds = [e.time for e in supervisor.trace if e.target == "HoldStill"]
    assert holds == [pytest.approx(15.0)] * 3


def test_laser_example_moves_on_with_the_users_event() -> None:
    ctx = RecordingContext(signals={("error", "CC_LaserOnTable"): 0.01})
    supervisor = load_skills(LASER).supervisor(ctx)
    supervisor.configure()
    supervisor.start()
    ctx.now = 1.0
    supervisor.send("e_next")
    supervisor.step(1.0)
    assert supervisor.active_states()["itasc"] == ["Running", "TraceFigureOnTableAndBarrel"]
    assert supervisor.active_states()["TraceOnBarrel"] == ["Running", "TraceSquareOnBarrel"]


def test_laser_example_against_wrong_names_reports_each_use() -> None:
    names = SkillNames(ccs={"CC_Other": ["x"]}, features=set(), joints=set())
    with pytest.raises(SkillFileError) as info:
        load_skills(LASER, names=names)
    lines = {(Path(i.pos.file).name, i.pos.line) for i in info.value.issues if i.pos}
    assert {13, 16, 21, 22} <= {n for f, n in lines if f == "trace_on_table.yaml"}
    assert ("composite_task.yaml", 32) in lines  # the monitor's error(CC_LaserOnTable)


# --------------------------------------------------------------------------- file format
def test_actions_and_nested_states_are_read(tmp_path: Path) -> None:
    write(
        tmp_path,
        """
        format: 1
        kind: composite_task
        events: {external: [e_go]}
        states:
          - name: A
            initial: A2
            states:
              - name: A1
              - name: A2
                transitions:
                  - {event: e_go, target: A1, guard: "time > 1"}
            entry:
              - set_gain: {task: CC_x, kp: 5}
              - set_weights: {task: CC_x, weights: [1, 0.5]}
              - set_setpoint: {task: CC_x, value: [0.1, 0.2]}
              - activate: CC_x
              - deactivate: {task: CC_x, ramp: 0.3}
              - start_generator: {task: CC_x, trajectory: {type: setpoint, value: [0, 0]}}
              - stop_generator: CC_x
        lifecycle:
          Stopping: [{send: e_bye}]
        """,
    )
    skills = load_skills(tmp_path, names=SkillNames(ccs={"CC_x": ["a", "b"]}))
    ctx = RecordingContext()
    supervisor = skills.supervisor(ctx)
    supervisor.configure()
    supervisor.start()
    assert supervisor.active_states()["itasc"] == ["Running", "A", "A2"]
    assert [c[0] for c in ctx.calls if c[0] != "lifecycle"] == [
        "set_gain",
        "set_weights",
        "set_setpoint",
        "set_global_weight",
        "start_generator",
        "stop_generator",
    ]
    assert ctx.of("set_gain") == [("CC_x", 5.0)]
    assert ctx.of("start_generator") == [("CC_x", {"type": "setpoint", "value": [0, 0]})]
    supervisor.stop()
    assert any(e.name == "e_bye" and e.source == "itasc:Stopping" for e in supervisor.events)


COMPOSITE_WITH_ERRORS = """\
format: 1
events:
  external: [e_user]
states:
  - name: A
    transitions:
      - {event: e_user, target: B}
      - {event: e_nobody_sends, target: B}
      - {event: e_user, target: Nowhere}
      - {event: e_user}
  - name: B
    entry:
      - activate: {task: CC_missing}
  - name: Island
monitors:
  - name: broken
    when: "error(CC_x) < < 1"
    raise: e_x
  - name: unknown_cc
    when: "error(CC_y) < 0.1 for 1 s"
    raise: e_y
"""


def test_every_kind_of_error_is_reported_at_once_with_its_position(tmp_path: Path) -> None:
    write(tmp_path, COMPOSITE_WITH_ERRORS)
    found = problems(tmp_path, SkillNames(ccs={"CC_x": ["a"]}))
    f = "composite_task.yaml"
    expected = [
        (f, 8, 17, "unknown event 'e_nobody_sends'"),
        (f, 9, 33, "unknown state 'Nowhere'"),
        (f, 10, 9, "has no target"),
        (f, 13, 9, "unknown task 'CC_missing'"),
        (f, 14, 11, "'Island' is unreachable"),
        (f, 17, 26, "monitor: expected a number"),
        (f, 20, 18, "unknown constraint-controller 'CC_y'"),
    ]
    assert [(a, b, c) for a, b, c, _ in found] == [(a, b, c) for a, b, c, _ in expected]
    for (_, _, _, message), (_, _, _, text) in zip(found, expected, strict=True):
        assert text in message
    with pytest.raises(SkillFileError, match=r"7 problems in skill files:\n  .*composite_task"):
        load_skills(tmp_path, names=SkillNames(ccs={"CC_x": ["a"]}))


def test_structure_errors(tmp_path: Path) -> None:
    write(
        tmp_path,
        """
        format: 1
        colour: blue
        states:
          - name: A
            initial: Missing
            states:
              - name: A1
            transitions:
              - {after: -1, target: A}
              - {target: A}
              - {after: 1, event: e_x, target: A}
            entry:
              - explode: now
              - send: [1]
          - name: A
          - name: Running
            transitions:
              - {guard: "os.system('rm')", target: A}
        """,
    )
    found = problems(tmp_path)
    f = "composite_task.yaml"
    assert has(found, f, 2, 1, "unknown key 'colour'")
    assert has(found, f, 5, 14, "unknown initial state 'Missing'")
    assert has(found, f, 9, 17, "after [s] must be ≥ 0")
    assert not has(found, f, 9, 9, "has no trigger")
    assert has(found, f, 10, 9, "has no trigger")
    assert has(found, f, 11, 9, "'after' cannot be combined with events")
    assert has(found, f, 13, 9, "unknown action 'explode'")
    assert has(found, f, 11, 27, "unknown event 'e_x'")
    assert has(found, f, 14, 15, "send must be a non-empty string")
    assert has(found, f, 15, 11, "duplicate state name 'A'")
    assert has(found, f, 16, 11, "'Running' is reserved")
    assert has(found, f, 18, 28, "guard: unexpected character")
    assert len(found) == 13  # and A1 is unreachable (A names a missing initial state)


def test_yaml_syntax_error_has_its_position(tmp_path: Path) -> None:
    write(tmp_path, "format: 1\nstates:\n  - name: A\n    entry: [send: e_x\n")
    found = problems(tmp_path)
    assert len(found) == 1 and found[0][0] == "composite_task.yaml"
    assert found[0][1] == 5 and "YAML syntax" in found[0][3]


def test_errors_of_several_files_come_together(tmp_path: Path) -> None:
    write(
        tmp_path,
        """
        format: 1
        states:
          - name: A
            entry: [{send: e_go}]
        """,
        table="""
        format: 1
        kind: task
        states:
          - name: Wait
            transitions:
              - {event: e_go, target: Work}
              - {event: e_stop_tracing, target: Wait}
          - name: Work
            entry:
              - activate: {}
        """,
        barrel="""
        format: 1
        kind: composite_task
        task: CC_b
        states: []
        """,
    )
    found = problems(tmp_path)
    assert has(found, "table.yaml", 7, 17, "unknown event 'e_stop_tracing'")
    assert has(found, "table.yaml", 10, 9, "Activate names no task")
    assert has(found, "barrel.yaml", 2, 7, "kind must be 'task'")
    assert has(found, "barrel.yaml", 1, 1, "has no states")
    # e_go is sent by the composite task file: known to the task file
    assert not any("e_go" in m for *_, m in found)


def test_e_done_needs_a_final_state_or_a_sender(tmp_path: Path) -> None:
    write(
        tmp_path,
        """
        format: 1
        states:
          - name: A
            transitions: [{event: e_done, target: B}]
          - name: B
            states:
              - name: B1
                transitions: [{after: 1, target: B2}]
              - name: B2
                final: true
            transitions: [{event: e_done, target: A}]
        """,
    )
    found = problems(tmp_path)
    assert len(found) == 1
    assert has(found, "composite_task.yaml", 4, 27, "state 'A' has no final sub-state")


def test_read_skill_file_returns_problems_without_raising(tmp_path: Path) -> None:
    path = tmp_path / "t.yaml"
    path.write_text("format: 2\nstates: {}\n")
    machine, issues = read_skill_file(path, "task")
    assert machine is not None and machine.name == "t"
    assert [(i.pos.line, i.pos.column) for i in issues if i.pos] == [(1, 9), (2, 9)]
    assert "unsupported format 2" in issues[0].message
    assert "states must be a list" in issues[1].message


def test_priority_events_declared_in_a_file(tmp_path: Path) -> None:
    write(
        tmp_path,
        """
        format: 1
        events: {external: [e_next], priority: [e_abort]}
        states:
          - name: A
            transitions:
              - {event: e_next, target: B}
              - {event: e_abort, target: Aborted}
            states:
              - name: A1
                transitions: [{event: e_abort, target: A2}]
              - name: A2
          - name: B
          - name: Aborted
        """,
    )
    ctx = RecordingContext()
    supervisor = load_skills(tmp_path).supervisor(ctx)
    supervisor.configure()
    supervisor.start()
    supervisor.send("e_next")
    supervisor.send("e_abort")
    supervisor.step(0.01)
    # e_abort jumped the queue and the outer transition pre-empted A1's
    assert supervisor.active_states()["itasc"] == ["Running", "Aborted"]
