"""FSM semantics of :mod:`studio.skills.fsm` as run by the supervisor: hierarchy, event
memory, priority, time and completion events, do-actions and run-to-completion order."""

from __future__ import annotations

import pytest
from conftest import Factory, Log, run_until

from studio.skills import (
    Activate,
    Deactivate,
    RecordingContext,
    Send,
    SkillFileError,
    StateMachine,
    Supervisor,
)


def composite_states(supervisor: Supervisor) -> list[str]:
    return supervisor.active_states()["itasc"][1:]


# ------------------------------------------------------------------------------ hierarchy
def hierarchy(log: Log) -> StateMachine:
    sm = StateMachine("h")
    sm.external("e_go", "e_inner", "e_up")
    a = sm.state("A", entry=[log.note("enter A")], exit=[log.note("exit A")])
    a1 = a.state("A1", entry=[log.note("enter A1")], exit=[log.note("exit A1")])
    a11 = a1.state("A11", entry=[log.note("enter A11")], exit=[log.note("exit A11")])
    a11.on("e_go", "B1", actions=[log.note("transition")])
    a11.on("e_inner", "A12")
    a1.state("A12", entry=[log.note("enter A12")], exit=[log.note("exit A12")])
    a.on("e_inner", "B")  # outer handler of the same event: the inner one wins
    a1.on("e_up", "A1")  # external self-transition of a composite state
    b = sm.state("B", entry=[log.note("enter B")], exit=[log.note("exit B")])
    b.state("B1", entry=[log.note("enter B1")])
    b.on("e_go", "A")
    return sm


def test_initial_entry_is_outermost_first(running: Factory, log: Log) -> None:
    supervisor = running(hierarchy(log))
    assert composite_states(supervisor) == ["A", "A1", "A11"]
    assert log.items == ["enter A", "enter A1", "enter A11"]


def test_exit_innermost_first_then_actions_then_entry_outermost_first(
    running: Factory, log: Log, ctx: RecordingContext
) -> None:
    supervisor = running(hierarchy(log))
    log.clear()
    supervisor.send("e_go")
    supervisor.step(0.01)
    assert log.items == [
        "exit A11",
        "exit A1",
        "exit A",
        "transition",
        "enter B",
        "enter B1",
    ]
    assert composite_states(supervisor) == ["B", "B1"]
    entry = supervisor.trace[-1]
    assert (entry.source, entry.target, entry.exited, entry.entered) == (
        "A11",
        "B1",
        ("A11", "A1", "A"),
        ("B", "B1"),
    )
    log.clear()
    supervisor.send("e_go")  # B → A enters A's initial chain again
    supervisor.step(0.02)
    assert log.items == ["exit B", "enter A", "enter A1", "enter A11"]


def test_innermost_transition_wins(running: Factory, log: Log) -> None:
    supervisor = running(hierarchy(log))
    supervisor.send("e_inner")
    supervisor.step(0.01)
    assert composite_states(supervisor) == ["A", "A1", "A12"]


def test_self_transition_of_composite_exits_and_reenters(running: Factory, log: Log) -> None:
    supervisor = running(hierarchy(log))
    supervisor.send("e_inner")
    supervisor.step(0.01)
    log.clear()
    supervisor.send("e_up")
    supervisor.step(0.02)
    assert log.items == ["exit A12", "exit A1", "enter A1", "enter A11"]


def test_document_order_and_guards_among_transitions_of_one_state(running: Factory) -> None:
    sm = StateMachine("order")
    sm.external("e_go")
    a = sm.state("A")
    a.on("e_go", "B", guard="time > 100")  # false: skipped
    a.on("e_go", "C")  # first enabled one: taken
    a.on("e_go", "D")
    for name in "BCD":
        sm.state(name).on("e_go", "A")
    supervisor = running(sm)
    supervisor.send("e_go")
    supervisor.step(0.01)
    assert composite_states(supervisor) == ["C"]


# ---------------------------------------------------------------------------- event memory
def test_when_all_waits_for_every_event_since_entering(running: Factory) -> None:
    sm = StateMachine("memory")
    sm.external("e_a", "e_b", "e_reset")
    wait = sm.state("Wait")
    wait.when_all(["e_a", "e_b"], "Go")
    wait.on("e_reset", "Wait")
    sm.state("Go").on("e_reset", "Wait")
    supervisor = running(sm)
    supervisor.send("e_b")
    supervisor.step(0.01)
    supervisor.send("e_b")
    supervisor.step(0.02)
    assert composite_states(supervisor) == ["Wait"]
    supervisor.send("e_a")
    supervisor.step(0.03)
    assert composite_states(supervisor) == ["Go"]
    # back in Wait: the memory starts empty again
    supervisor.send("e_a")
    supervisor.send("e_reset")
    supervisor.step(0.04)
    supervisor.send("e_b")
    supervisor.step(0.05)
    assert composite_states(supervisor) == ["Wait"]
    supervisor.send("e_a")
    supervisor.step(0.06)
    assert composite_states(supervisor) == ["Go"]


def test_event_with_when_all_needs_the_remembered_events(running: Factory) -> None:
    sm = StateMachine("memory")
    sm.external("e_a", "e_go")
    sm.state("Wait").on("e_go", "Go", when_all=["e_a"])
    sm.state("Go")
    supervisor = running(sm)
    supervisor.send("e_go")
    supervisor.step(0.01)
    assert composite_states(supervisor) == ["Wait"]
    supervisor.send("e_a")
    supervisor.send("e_go")
    supervisor.step(0.02)
    assert composite_states(supervisor) == ["Go"]


# ------------------------------------------------------------------------- priority events
def test_emergency_preempts_queued_events_and_inner_handlers(
    running: Factory, ctx: RecordingContext
) -> None:
    sm = StateMachine("prio")
    sm.external("e_next")
    a = sm.state("A", entry=[Activate("CC_x")])
    a.on("e_next", "B")
    a.on("e_emergency", "B")  # an inner handler: pre-empted by the "from anywhere" one
    sm.state("B")
    task = StateMachine("T", task="CC_y")
    task.state("On", entry=[Activate(ramp=1.0)])
    supervisor = running(sm, [task])
    supervisor.step(0.1)
    supervisor.send("e_next")
    supervisor.send("e_emergency")
    supervisor.step(0.2)
    states = supervisor.active_states()
    assert states == {
        "application": ["Emergency"],
        "itasc": ["Emergency"],
        "T": ["Emergency"],
    }
    # e_emergency was handled first, so e_next found no handler (and B was never entered)
    assert all(entry.target != "B" for entry in supervisor.trace)
    assert ctx.weights["CC_y"] == 0.0 and not supervisor.executor.ramps
    assert ("lifecycle", "itasc", "itasc", "Emergency") in ctx.calls
    supervisor.send("e_emergency")  # already there: no re-entry
    supervisor.step(0.3)
    assert [e.target for e in supervisor.trace].count("Emergency") == 3
    assert supervisor.in_emergency


# ---------------------------------------------------------------------------- time events
def test_after_fires_at_the_first_step_past_the_duration(
    running: Factory, ctx: RecordingContext
) -> None:
    sm = StateMachine("timed")
    sm.external("e_again")
    a = sm.state("A")
    a.after(2.5, "B")
    b = sm.state("B")
    b.on("e_again", "A")
    supervisor = running(sm)
    run_until(supervisor, ctx, 2.49)
    assert composite_states(supervisor) == ["A"]
    run_until(supervisor, ctx, 2.5)
    assert composite_states(supervisor) == ["B"]
    assert supervisor.trace[-1].time == pytest.approx(2.5)
    assert supervisor.trace[-1].trigger == "after 2.5 s"
    # re-entering A restarts its timer
    supervisor.send("e_again")
    run_until(supervisor, ctx, 3.0)
    assert composite_states(supervisor) == ["A"]
    run_until(supervisor, ctx, 5.0)
    assert composite_states(supervisor) == ["A"]  # entered at 2.51, when e_again was handled
    run_until(supervisor, ctx, 5.01)
    assert composite_states(supervisor) == ["B"]
    assert supervisor.trace[-1].time == pytest.approx(5.01)


def test_parent_timer_counts_from_the_parent_entry(running: Factory, ctx: RecordingContext) -> None:
    sm = StateMachine("timed")
    p = sm.state("P")
    p.after(1.0, "Out")
    p.state("P1").after(0.4, "P2")
    p.state("P2").after(0.4, "P1")
    sm.state("Out")
    supervisor = running(sm)
    run_until(supervisor, ctx, 0.99)
    assert composite_states(supervisor) == ["P", "P1"]  # P1 → P2 → P1 meanwhile
    run_until(supervisor, ctx, 1.0)
    assert composite_states(supervisor) == ["Out"]


def test_guard_only_transition_and_time_in_state(running: Factory, ctx: RecordingContext) -> None:
    sm = StateMachine("guarded")
    sm.state("A").when("time_in_state >= 0.3 and error(CC_x) < 0.01", "B")
    sm.state("B")
    ctx.signals[("error", "CC_x")] = 1.0
    supervisor = running(sm)
    run_until(supervisor, ctx, 1.0)
    assert composite_states(supervisor) == ["A"]
    ctx.signals[("error", "CC_x")] = 0.0
    run_until(supervisor, ctx, 1.01)
    assert composite_states(supervisor) == ["B"]


# ---------------------------------------------------------------------- completion events
def test_final_substate_raises_e_done_locally(running: Factory) -> None:
    sm = StateMachine("done")
    sm.external("e_finish")
    work = sm.state("Work")
    work.state("Busy").on("e_finish", "Finished")
    work.final_state("Finished")
    work.on("e_done", "Next")
    sm.state("Next")
    other = StateMachine("Other", task="CC_y")
    idle = other.state("Idle2")
    idle.on("e_done", "Wrong")
    idle.state("Inner").on("e_never", "Sub2")
    idle.final_state("Sub2")
    other.state("Wrong")
    other.external("e_never")
    supervisor = running(sm, [other])
    supervisor.send("e_finish")
    supervisor.step(0.01)
    assert composite_states(supervisor) == ["Next"]
    # the composite FSM's e_done did not reach the task FSM
    assert supervisor.active_states()["Other"] == ["Running", "Idle2", "Inner"]
    done = [e for e in supervisor.events if e.name == "e_done" and e.time == 0.01]
    assert [(e.source, e.target) for e in done] == [("itasc:Finished", "itasc")]


def test_e_done_raised_by_an_action(running: Factory) -> None:
    sm = StateMachine("done")
    a = sm.state("A", entry=[Send("e_done")])
    a.on("e_done", "B")
    sm.state("B")
    supervisor = running(sm)
    assert composite_states(supervisor) == ["B"]


# -------------------------------------------------------------------------- do-actions
def test_do_actions_run_every_step_outermost_first(running: Factory, log: Log) -> None:
    sm = StateMachine("do")
    sm.external("e_leave")
    outer = sm.state("Outer", do=[log.note("outer")])
    outer.state("Inner", do=[log.note("inner")])
    outer.on("e_leave", "Away")
    sm.state("Away")
    supervisor = running(sm)
    assert log.items == []  # configure/start run no step
    for k in range(3):
        supervisor.step(0.01 * (k + 1))
    assert log.items == ["outer", "inner"] * 3
    supervisor.send("e_leave")
    supervisor.step(0.04)
    supervisor.step(0.05)
    assert log.items == ["outer", "inner"] * 3


def test_events_of_do_actions_wait_for_the_next_step(running: Factory) -> None:
    sm = StateMachine("do")
    sm.state("A", do=[Send("e_tick")]).on("e_tick", "B")
    sm.state("B")
    supervisor = running(sm)
    supervisor.step(0.01)
    assert composite_states(supervisor) == ["A"]
    supervisor.step(0.02)
    assert composite_states(supervisor) == ["B"]
    assert supervisor.trace[-1].time == 0.02


# ------------------------------------------------------------------------ run to completion
def test_run_to_completion_order(running: Factory, log: Log) -> None:
    """Events raised while handling one are queued (FIFO) and handled after it."""
    sm = StateMachine("rtc")
    sm.external("e_go")
    a = sm.state("A")
    a.on("e_go", "B", actions=[Send("e_1"), log.note("action")])
    b = sm.state("B", entry=[Send("e_2"), log.note("enter B")])
    b.on("e_2", "C", actions=[log.note("B on e_2")])
    b.on("e_1", "D", guard="false")
    sm.state("C", entry=[log.note("enter C")])
    sm.state("D")
    listener = StateMachine("Listener", task="CC_l")
    listen = listener.state("Listen")
    listen.on("e_1", "Got1", actions=[log.note("listener e_1")])
    listener.state("Got1").on("e_2", "Got2", actions=[log.note("listener e_2")])
    listener.state("Got2")
    supervisor = running(sm, [listener])
    log.clear()
    supervisor.send("e_go")
    supervisor.step(0.01)
    # e_1 (raised by the transition) is handled after the whole step A → B, entry included,
    # and before e_2 (raised later, by B's entry); every FSM sees e_1 before e_2
    assert log.items == [
        "action",
        "enter B",
        "listener e_1",
        "B on e_2",
        "enter C",
        "listener e_2",
    ]
    names = [(e.name, e.time) for e in supervisor.events[-3:]]
    assert names == [("e_go", 0.0), ("e_1", 0.01), ("e_2", 0.01)]


def test_event_loops_are_stopped(running: Factory) -> None:
    sm = StateMachine("loop")
    sm.state("A", entry=[Send("e_ping")]).on("e_ping", "B")
    sm.state("B", entry=[Send("e_ping")]).on("e_ping", "A")
    with pytest.raises(Exception, match="event loop"):
        running(sm)


# ------------------------------------------------------------------------------ ramps
def test_activation_ramp_is_linear_and_ends_exactly_at_one(
    running: Factory, ctx: RecordingContext
) -> None:
    sm = StateMachine("ramp", task="CC_x")
    sm.external("e_off")
    sm.state("On", entry=[Activate(ramp=0.5)]).on("e_off", "Off")
    sm.state("Off", entry=[Deactivate(ramp=0.2)])
    supervisor = running(None, [sm])
    dt = 0.002
    assert ctx.weights.get("CC_x", 0.0) == 0.0  # the ramp starts from the current weight
    values = []
    for k in range(1, 300):
        ctx.now = k * dt
        supervisor.step(ctx.now)
        values.append(ctx.weights["CC_x"])
    for k, value in enumerate(values[:249], start=1):
        assert value == pytest.approx(k * dt / 0.5, abs=1e-12)
    assert values[249] == 1.0 and values[-1] == 1.0
    sets = [w for (task, w) in ctx.of("set_global_weight")]
    assert sets.count(1.0) == 1  # no more weight changes once the ramp ended
    assert max(abs(b - a) for a, b in zip([0.0, *values], values, strict=False)) <= dt / 0.5 + 1e-12
    supervisor.send("e_off")
    run_until(supervisor, ctx, ctx.now + 0.1, dt)
    # the ramp started at the step that handled e_off, one step after it was sent
    assert ctx.weights["CC_x"] == pytest.approx(1.0 - (0.1 - dt) / 0.2, abs=1e-9)
    run_until(supervisor, ctx, ctx.now + 0.1, dt)
    assert ctx.weights["CC_x"] == pytest.approx(dt / 0.2, abs=1e-9)
    run_until(supervisor, ctx, ctx.now + dt, dt)
    assert ctx.weights["CC_x"] == 0.0


def test_activation_without_ramp_is_immediate(running: Factory, ctx: RecordingContext) -> None:
    sm = StateMachine("now", task="CC_x")
    sm.state("On", entry=[Activate(weight=0.7)])
    running(None, [sm])
    assert ctx.weights["CC_x"] == 0.7


# -------------------------------------------------------------------------- code checks
def test_code_built_fsms_are_validated_all_at_once(ctx: RecordingContext) -> None:
    sm = StateMachine("bad")
    a = sm.state("A")
    a.on("e_nobody", "Nowhere")
    sm.state("Lonely")
    a.transition(None, event="e_nobody")
    with pytest.raises(SkillFileError) as info:
        Supervisor(ctx, sm)
    messages = [issue.message for issue in info.value.issues]
    assert any("unknown state 'Nowhere'" in m for m in messages)
    assert any("'Lonely' is unreachable" in m for m in messages)
    assert any("has no target" in m for m in messages)
    assert sum("unknown event 'e_nobody'" in m for m in messages) == 2
