"""Carrying a supervisor's run into a fresh one built from the same skills
(:meth:`Supervisor.snapshot`, :meth:`Supervisor.restore`), and renaming references in
skill texts."""

from __future__ import annotations

import pytest

from studio.skills import Activate, RecordingContext, SkillError, StateMachine, Supervisor
from studio.skills.references import rename_in_text


def skills() -> tuple[StateMachine, list[StateMachine]]:
    composite = StateMachine("composite")
    first = composite.state("First")
    first.after(2.0, "Second")
    first.when_all(["e_a", "e_b"], "Third")
    composite.state("Second")
    composite.state("Third")
    composite.external("e_a", "e_b")
    composite.monitor("low", "error(CC_x) < 0.1 for 1 s", "e_low", state="First")
    composite.state("Low")
    first.on("e_low", "Low")
    task = StateMachine("TaskX", task="CC_x")
    task.state("On", entry=[Activate(ramp=4.0)])
    return composite, [task]


def started(ctx: RecordingContext) -> Supervisor:
    composite, tasks = skills()
    supervisor = Supervisor(ctx, composite, tasks)
    supervisor.configure()
    supervisor.start()
    return supervisor


def step(supervisor: Supervisor, ctx: RecordingContext, t: float) -> None:
    ctx.now = t
    supervisor.step(t)


def test_the_run_goes_on_where_it_was() -> None:
    ctx = RecordingContext(signals={("error", "CC_x"): 0.05})
    old = started(ctx)
    old.send("e_a")
    step(old, ctx, 0.5)
    step(old, ctx, 1.2)  # the monitor's condition holds since 0.5 s
    assert old.active_states()["itasc"][-1] == "First"
    weight = ctx.weights["CC_x"]
    assert 0.0 < weight < 1.0  # the ramp of TaskX is under way

    composite, tasks = skills()
    fresh = Supervisor(ctx, composite, tasks)
    fresh.restore(old.snapshot())
    assert fresh.active_states() == old.active_states()
    assert fresh.trace == old.trace and fresh.events == old.events
    # event memory: e_a was seen in First, so e_b completes the when_all
    fresh.send("e_b")
    ctx.signals[("error", "CC_x")] = 1.0  # and the monitor does not fire
    step(fresh, ctx, 1.3)
    assert fresh.active_states()["itasc"][-1] == "Third"
    # the ramp continued from the same start: w(t) = (t − t0)/T with t0 = 0
    assert ctx.weights["CC_x"] == pytest.approx(1.3 / 4.0)


def test_the_entry_time_and_the_monitor_carry_over() -> None:
    ctx = RecordingContext(signals={("error", "CC_x"): 0.05})
    old = started(ctx)
    step(old, ctx, 0.2)
    step(old, ctx, 0.9)  # the monitor has held since 0.2 s: it fires at 1.2 s
    composite, tasks = skills()
    fresh = Supervisor(ctx, composite, tasks)
    fresh.restore(old.snapshot())
    step(fresh, ctx, 1.1)
    assert fresh.active_states()["itasc"][-1] == "First"
    step(fresh, ctx, 1.2)
    assert fresh.active_states()["itasc"][-1] == "Low"


def test_the_after_transition_counts_from_the_first_entry() -> None:
    ctx = RecordingContext(signals={("error", "CC_x"): 1.0})
    old = started(ctx)
    step(old, ctx, 1.5)
    composite, tasks = skills()
    fresh = Supervisor(ctx, composite, tasks)
    fresh.restore(old.snapshot())
    step(fresh, ctx, 1.9)
    assert fresh.active_states()["itasc"][-1] == "First"
    step(fresh, ctx, 2.0)
    assert fresh.active_states()["itasc"][-1] == "Second"


def test_other_machines_refuse_the_snapshot() -> None:
    ctx = RecordingContext()
    old = started(ctx)
    other = StateMachine("composite")
    other.state("Elsewhere")
    other.monitor("low", "error(CC_x) < 0.1 for 1 s", "e_low", state="Elsewhere")
    fresh = Supervisor(ctx, other, skills()[1])
    with pytest.raises(SkillError, match="no state 'First'"):
        fresh.restore(old.snapshot())
    assert fresh.active_states()["itasc"] == []  # nothing was changed


TEXT = """\
# CC_a is the laser task; CC_ab its neighbour
task: CC_a
states:
  - name: On
    entry:
      - activate: {task: CC_ab, weight: 0.5}   # CC_a stays
      - set_gain: {task: "CC_a", kp: [1.0]}
monitors:
  - {name: m, when: "error(CC_a.x) < 0.1 and feature(VKC_a.d) > 0", raise: e_m}
CC_a: not a reference (a key)
"""


def test_rename_in_text_touches_only_the_scalar_values() -> None:
    renamed = rename_in_text(TEXT, {"CC_a": "CC_new", "VKC_a": "VKC_new"})
    assert renamed == (
        TEXT.replace("task: CC_a\n", "task: CC_new\n")
        .replace('"CC_a"', '"CC_new"')
        .replace("error(CC_a.x)", "error(CC_new.x)")
        .replace("feature(VKC_a.d)", "feature(VKC_new.d)")
    )
    assert "# CC_a is the laser task" in renamed and "CC_ab" in renamed
    assert "CC_a: not a reference" in renamed
    assert rename_in_text("states: [", {"CC_a": "CC_b"}) == "states: ["  # unparsable: as is


def test_rename_in_text_after_non_ascii_text() -> None:
    text = '# χf — “quotes”\ntask: CC_a   # é\nx: ["error(CC_a) < 1"]\n'
    assert rename_in_text(text, {"CC_a": "CC_bb"}) == text.replace("CC_a", "CC_bb")
