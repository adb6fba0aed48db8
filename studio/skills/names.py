"""The names skills may use (CCs and their outputs, features, joints) and the checks of a
skill set: structure, reserved names, events nothing raises, unknown references."""

from __future__ import annotations

from collections.abc import Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from studio.skills.actions import (
    Action,
    Send,
    SetGain,
    SetSetpoint,
    SetWeights,
    StartGenerator,
)
from studio.skills.errors import Issue, SourcePos
from studio.skills.fsm import DONE, State, StateMachine

if TYPE_CHECKING:
    from studio.application import Application

from studio.skills.lifecycle import RESERVED_STATES, lifecycle_events

__all__ = ["SkillNames", "check_skills", "name_issues"]


@dataclass(frozen=True)
class SkillNames:
    """The names skills may refer to: CCs (with their outputs), features, joints.

    ``features`` are ``VKC.name``, ``joints`` ``Robot.joint``. A ``None`` collection is not
    checked.
    """

    ccs: Mapping[str, Sequence[str]] | None = None
    features: Collection[str] | None = None
    joints: Collection[str] | None = None

    @classmethod
    def from_application(cls, app: Application) -> SkillNames:
        return cls(
            ccs={name: list(cc.output_names) for name, cc in app.ccs.items()},
            features={f"{v}.{f}" for v, vkc in app.vkcs.items() for f in vkc.feature_names},
            joints=set(app.scene.joint_names()),
        )


def _near(name: str, known: Iterable[str]) -> str:
    listed = sorted(known)
    shown = ", ".join(listed[:12]) + (", …" if len(listed) > 12 else "")
    return shown or "none"


def _check_names(machine: StateMachine, names: SkillNames) -> list[Issue]:
    issues: list[Issue] = []
    ccs = names.ccs
    for action, where in machine.all_actions():
        task = action.task_name if hasattr(action, "task") else None
        if hasattr(action, "task") and task is None:
            task = machine.task
            if task is None:
                issues.append(
                    Issue(
                        f"{where}: {type(action).__name__} names no task (give task:, or set "
                        "task: at the top of a task file)",
                        action.pos,
                    )
                )
                continue
        if ccs is None or task is None:
            continue
        if task not in ccs:
            issues.append(
                Issue(
                    f"{where}: unknown task {task!r} (constraint-controllers: {_near(task, ccs)})",
                    action.pos,
                )
            )
            continue
        m = len(ccs[task])
        message = _payload_problem(action, m)
        if message:
            issues.append(Issue(f"{where}: {message}", action.pos))
    checks: list[tuple[Any, SourcePos | None, str]] = []
    for item in machine.monitors:
        checks.append((item.condition, item.pos, f"monitor {item.name!r}"))
    for state in machine.states.values():
        for transition in state.transitions:
            if transition.guard is not None:
                checks.append(
                    (
                        transition.guard,
                        transition.guard_pos,
                        f"guard of a transition from {state.name!r}",
                    )
                )
    for transition in machine.root.transitions:
        if transition.guard is not None:
            checks.append(
                (transition.guard, transition.guard_pos, "guard of a transition from anywhere")
            )
    for condition, pos, what in checks:
        for ref in condition.refs:
            at = pos.shifted(ref.offset) if pos is not None else None
            problem = _ref_problem(ref.kind, ref.name, names)
            if problem:
                issues.append(Issue(f"{what}: {problem}", at))
    return issues


def _payload_problem(action: Action, m: int) -> str:
    if isinstance(action, SetSetpoint) and len(action.value) != m:
        return f"set_setpoint needs {m} values (one per output), got {len(action.value)}"
    if isinstance(action, SetWeights) and len(action.weights) not in (1, m):
        return f"set_weights needs 1 or {m} values, got {len(action.weights)}"
    if isinstance(action, SetGain) and len(action.kp) not in (1, m):
        return f"set_gain needs 1 or {m} values, got {len(action.kp)}"
    if isinstance(action, StartGenerator) and action.trajectory is not None:
        from studio.tasks.trajectories import trajectory_from_spec

        try:
            trajectory_from_spec(action.trajectory, m)
        except ValueError as error:
            return str(error)
    return ""


def _ref_problem(kind: str, name: str, names: SkillNames) -> str:
    if kind in ("error", "y"):
        if names.ccs is None:
            return ""
        cc, _, output = name.partition(".")
        if cc not in names.ccs:
            return f"unknown constraint-controller {cc!r} (known: {_near(cc, names.ccs)})"
        outputs = names.ccs[cc]
        if output and output not in outputs:
            return f"CC {cc!r} has no output {output!r} (outputs: {', '.join(outputs)})"
        if kind == "y" and not output and len(outputs) != 1:
            return f"y({name}) needs an output: y({cc}.{outputs[0]})"
        return ""
    if kind == "feature":
        if names.features is not None and name not in names.features:
            return f"unknown feature coordinate {name!r} (known: {_near(name, names.features)})"
        return ""
    if kind == "joint" and names.joints is not None and name not in names.joints:
        return f"unknown joint {name!r} (known: {_near(name, names.joints)})"
    return ""


def name_issues(machines: Iterable[StateMachine], names: SkillNames) -> list[Issue]:
    """The references of ``machines`` (tasks, signals, payloads) that ``names`` lack."""
    return [issue for machine in machines for issue in _check_names(machine, names)]


def check_skills(
    composite: StateMachine | None,
    tasks: Sequence[StateMachine],
    names: SkillNames | None = None,
) -> list[Issue]:
    """All problems of a skill set: each FSM's structure, reserved and duplicate names,
    events that nothing raises, and (with ``names``) unknown tasks, signals and payloads."""
    machines = [m for m in (composite, *tasks) if m is not None]
    issues: list[Issue] = []
    seen: dict[str, StateMachine] = {}
    for task in tasks:
        if task.name in seen or task.name in ("application", "itasc"):
            issues.append(Issue(f"duplicate task FSM name {task.name!r}", task.pos))
        seen[task.name] = task
    raised = lifecycle_events(t.name for t in tasks)
    for machine in machines:
        raised |= machine.raised_events() | machine.external_events | machine.priority_events
    for machine in machines:
        issues.extend(machine.check())
        for state in machine.states.values():
            if state.name in RESERVED_STATES:
                issues.append(
                    Issue(
                        f"state name {state.name!r} is reserved for the lifecycle "
                        f"({', '.join(sorted(RESERVED_STATES))})",
                        state.pos,
                    )
                )
        for event, pos, transition in machine.used_events():
            if event == DONE:
                if not _done_possible(machine, transition.source):
                    issues.append(
                        Issue(
                            f"unknown event {DONE!r}: state {transition.source.name!r} has "
                            "no final sub-state and no action of this FSM sends e_done",
                            pos,
                        )
                    )
                continue
            if event not in raised:
                issues.append(
                    Issue(
                        f"unknown event {event!r}: nothing raises it (no send action or monitor; "
                        "declare it under events: external: if the user sends it)",
                        pos,
                    )
                )
        issues.extend(_check_names(machine, names or SkillNames()))
    return issues


def _done_possible(machine: StateMachine, source: State) -> bool:
    if any(child.final for child in source.children):
        return True
    return any(isinstance(a, Send) and a.event == DONE for a, _ in machine.all_actions())
