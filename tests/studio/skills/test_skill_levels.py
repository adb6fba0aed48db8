"""The three levels' lifecycle, monitors, and the supervisor's report."""

from __future__ import annotations

import pytest
from conftest import Factory, run_until

from studio.skills import (
    Activate,
    RecordingContext,
    SkillError,
    StartGenerator,
    StateMachine,
    Supervisor,
)


def two_tasks() -> list[StateMachine]:
    tasks = []
    for name in ("TaskA", "TaskB"):
        sm = StateMachine(name, task=f"CC_{name}")
        sm.state("Work", entry=[StartGenerator(), Activate()])
        tasks.append(sm)
    return tasks


def composite() -> StateMachine:
    sm = StateMachine("composite")
    sm.state("Behave")
    return sm


def test_lifecycle_sequence_follows_from_events(ctx: RecordingContext) -> None:
    supervisor = Supervisor(ctx, composite(), two_tasks())
    assert supervisor.active_states() == {"application": [], "itasc": [], "TaskA": [], "TaskB": []}
    supervisor.configure()
    assert supervisor.active_states() == {
        "application": ["Configured"],
        "itasc": ["Configured"],
        "TaskA": ["Configured"],
        "TaskB": ["Configured"],
    }
    assert not supervisor.running
    supervisor.start()
    assert supervisor.running
    supervisor.stop()
    changes = [(e.machine, e.target, e.trigger) for e in supervisor.trace if e.trigger != "start"]
    assert changes == [
        ("application", "Configuring", "e_configure"),
        ("itasc", "Configuring", "e_configureITaSC"),
        ("TaskA", "Configuring", "e_configureTasks"),
        ("TaskB", "Configuring", "e_configureTasks"),
        ("TaskA", "Configured", "e_done"),
        ("TaskB", "Configured", "e_done"),
        ("itasc", "Configured", "when_all[e_TaskAConfigured, e_TaskBConfigured]"),
        ("application", "Configured", "e_ITaSCConfigured"),
        ("application", "Starting", "e_start"),
        ("itasc", "Starting", "e_startITaSC"),
        ("TaskA", "Starting", "e_startTasks"),
        ("TaskB", "Starting", "e_startTasks"),
        ("TaskA", "Started", "e_done"),
        ("TaskB", "Started", "e_done"),
        ("itasc", "Started", "when_all[e_TaskAStarted, e_TaskBStarted]"),
        ("application", "Started", "e_ITaSCStarted"),
        ("application", "Running", "e_done"),
        ("itasc", "Running", "e_runITaSC"),
        ("TaskA", "Running", "e_runTasks"),
        ("TaskB", "Running", "e_runTasks"),
        ("application", "Stopping", "e_stop"),
        ("itasc", "Stopping", "e_stopITaSC"),
        ("TaskA", "Stopping", "e_stopTasks"),
        ("TaskB", "Stopping", "e_stopTasks"),
        ("TaskA", "Stopped", "e_done"),
        ("TaskB", "Stopped", "e_done"),
        ("itasc", "Stopped", "when_all[e_TaskAStopped, e_TaskBStopped]"),
        ("application", "Stopped", "e_ITaSCStopped"),
    ]
    hooks = [c[1:] for c in ctx.calls if c[0] == "lifecycle"]
    assert hooks[:3] == [
        ("application", "application", "Configuring"),
        ("itasc", "itasc", "Configuring"),
        ("task", "TaskA", "Configuring"),
    ]
    # the running sub-FSMs were entered after their Running state, and Stopping switched off
    assert ctx.of("start_generator") == [("CC_TaskA", None), ("CC_TaskB", None)]
    assert ctx.of("stop_generator") == [("CC_TaskA",), ("CC_TaskB",)]
    assert ctx.weights == {"CC_TaskA": 0.0, "CC_TaskB": 0.0}


def test_lifecycle_calls_out_of_order_fail(ctx: RecordingContext) -> None:
    supervisor = Supervisor(ctx, composite(), two_tasks())
    with pytest.raises(SkillError, match="application FSM is in Idle, not Running"):
        supervisor.start()


def test_levels_without_tasks_or_composite(ctx: RecordingContext) -> None:
    supervisor = Supervisor(ctx)
    supervisor.configure()
    supervisor.start()
    assert supervisor.active_states() == {"application": ["Running"], "itasc": ["Running"]}
    supervisor.stop()
    assert supervisor.active_states() == {"application": ["Stopped"], "itasc": ["Stopped"]}


def test_user_state_names_must_not_be_lifecycle_names(ctx: RecordingContext) -> None:
    sm = StateMachine("composite")
    sm.state("Running")
    with pytest.raises(SkillError, match="'Running' is reserved"):
        Supervisor(ctx, sm)


def test_report_has_trace_and_events(running: Factory) -> None:
    supervisor = running(composite())
    report = supervisor.report()
    assert report["fsm_trace"][0] == {
        "time": 0.0,
        "level": "application",
        "machine": "application",
        "trigger": "start",
        "source": None,
        "target": "Idle",
        "exited": [],
        "entered": ["Idle"],
    }
    assert report["events"][0] == {"time": 0.0, "name": "e_configure", "source": "supervisor"}
    assert {
        "time": 0.0,
        "name": "e_done",
        "source": "application:Started",
        "target": "application",
    } in report["events"]


# ------------------------------------------------------------------------------ monitors
def monitored(duration: str = "for 0.5 s") -> StateMachine:
    sm = StateMachine("mon")
    sm.external("e_leave", "e_back")
    watch = sm.state("Watch")
    watch.on("e_converged", "Converged")
    watch.on("e_leave", "Away")
    sm.state("Converged").on("e_back", "Watch")
    sm.state("Away").on("e_back", "Watch")
    sm.monitor("conv", f"error(CC_x) < 0.001 {duration}", "e_converged", state="Watch")
    return sm


def fired(supervisor: Supervisor) -> list[float]:
    return [round(e.time, 6) for e in supervisor.events if e.source == "monitor:conv"]


def test_monitor_fires_after_holding_for_its_duration(
    running: Factory, ctx: RecordingContext
) -> None:
    ctx.signals[("error", "CC_x")] = 0.0005
    supervisor = running(monitored())
    run_until(supervisor, ctx, 0.49)
    assert fired(supervisor) == []
    run_until(supervisor, ctx, 0.51)
    assert fired(supervisor) == [0.51]  # true since the first step at 0.01
    assert supervisor.active_states()["itasc"] == ["Running", "Converged"]


def test_monitor_needs_the_condition_continuously(running: Factory, ctx: RecordingContext) -> None:
    ctx.signals[("error", "CC_x")] = 0.0005
    supervisor = running(monitored())
    run_until(supervisor, ctx, 0.3)
    ctx.signals[("error", "CC_x")] = 0.01
    run_until(supervisor, ctx, 0.31)
    ctx.signals[("error", "CC_x")] = 0.0005
    run_until(supervisor, ctx, 0.81)
    assert fired(supervisor) == []
    run_until(supervisor, ctx, 0.82)
    assert fired(supervisor) == [0.82]


def test_monitor_fires_once_per_rising_edge_and_rearms(
    running: Factory, ctx: RecordingContext
) -> None:
    sm = StateMachine("mon")
    sm.state("Watch")
    sm.monitor("conv", "joint(Robot.j1) > 1.0", "e_high")
    sm.external("e_high")
    ctx.signals[("joint", "Robot.j1")] = 2.0
    supervisor = running(sm)
    run_until(supervisor, ctx, 0.1)
    assert fired(supervisor) == [0.01]
    ctx.signals[("joint", "Robot.j1")] = 0.0
    run_until(supervisor, ctx, 0.2)
    ctx.signals[("joint", "Robot.j1")] = 2.0
    run_until(supervisor, ctx, 0.3)
    assert fired(supervisor) == [0.01, 0.21]


def test_monitor_is_armed_only_in_its_state_and_restarts_on_entry(
    running: Factory, ctx: RecordingContext
) -> None:
    ctx.signals[("error", "CC_x")] = 0.0
    supervisor = running(monitored())
    run_until(supervisor, ctx, 0.4)
    supervisor.send("e_leave")
    run_until(supervisor, ctx, 1.0)
    assert fired(supervisor) == []  # disarmed in Away
    supervisor.send("e_back")
    run_until(supervisor, ctx, 1.5)
    assert fired(supervisor) == []  # armed again at 1.01: needs 0.5 s from there
    run_until(supervisor, ctx, 1.51)
    assert fired(supervisor) == [1.51]


def test_monitor_on_time_in_state(running: Factory, ctx: RecordingContext) -> None:
    sm = StateMachine("mon")
    sm.state("Watch").on("e_late", "Late")
    sm.state("Late")
    sm.monitor("late", "time_in_state > 3", "e_late", state="Watch")
    supervisor = running(sm)
    run_until(supervisor, ctx, 3.0)
    assert supervisor.active_states()["itasc"] == ["Running", "Watch"]
    run_until(supervisor, ctx, 3.01)
    assert supervisor.active_states()["itasc"] == ["Running", "Late"]


def test_monitor_without_duration_and_feature_signal(
    running: Factory, ctx: RecordingContext
) -> None:
    sm = StateMachine("mon")
    sm.state("Watch").on("e_far", "Far")
    sm.state("Far")
    sm.monitor("far", "feature(VKC_a.d) > 0.3", "e_far")
    ctx.signals[("feature", "VKC_a.d")] = 0.2
    supervisor = running(sm)
    run_until(supervisor, ctx, 0.1)
    ctx.signals[("feature", "VKC_a.d")] = 0.31
    run_until(supervisor, ctx, 0.11)
    assert supervisor.active_states()["itasc"] == ["Running", "Far"]
