"""Hierarchical state machines: the model and a Python builder API (the interpreter is
:mod:`studio.skills.fsm_run`).

Model: a :class:`StateMachine` has an implicit root state (always active); states may have
sub-states (then they name an ``initial`` one) or be ``final``; a state marked ``end`` is an
intended end (the machine rests there on purpose; unlike ``final`` it raises nothing). A
transition belongs to its source state and is triggered by

* ``event``: that event arrives (optionally also requiring ``when_all``);
* ``when_all`` alone: the arrival of the last missing one of these events, counted since
  the source state was entered (event memory);
* ``after``: the source state has been active for that many seconds (time event);
* ``guard`` alone: the guard holds at a step (change event);

and, in every case, its ``guard`` holding. Transitions of the root are "from anywhere" and
are not taken when their target is already active.

Run-to-completion (:class:`~studio.skills.fsm_run.MachineRun`): one event is handled
completely before the next: the event is remembered in every active state, then the
*innermost* active state's transitions are tried first, in document order, then its
parent's, and so on up to the root; the first enabled transition fires. For *priority*
events the order is reversed (root first), so "from anywhere" transitions on ``e_emergency``
pre-empt inner handlers. Firing exits the active states below the transition's domain
innermost-first (exit actions), runs the transition's actions, then enters the states down
to the target outermost-first (entry actions) and the initial sub-states of a composite
target. Entering a ``final`` state raises ``e_done`` in the same machine. Events raised
meanwhile are queued, never handled inside the step that raised them (see
:mod:`studio.skills.levels` for the queue).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

from studio.skills.actions import Action, with_task
from studio.skills.errors import Issue, SourcePos
from studio.skills.expressions import Condition, Env, parse_condition
from studio.skills.monitors import Monitor

__all__ = [
    "DONE",
    "EMERGENCY",
    "State",
    "StateMachine",
    "Transition",
]

#: Completion event: raised on entering a final state, or by an action; local to its FSM.
DONE = "e_done"
#: The priority event that leads every level to its Emergency state.
EMERGENCY = "e_emergency"

#: Tolerance [s] of time events (``after``).
TIME_EPSILON = 1e-9

GuardLike = str | Condition | Callable[[Env], bool] | None


def _guard(guard: GuardLike) -> Condition | None:
    if guard is None or isinstance(guard, Condition):
        return guard
    if isinstance(guard, str):
        return parse_condition(guard)
    return Condition(getattr(guard, "__name__", "<python guard>"), guard)


@dataclass(eq=False)
class Transition:
    """A transition from ``source`` to the state named ``target``."""

    source: State
    target: str | None
    event: str | None = None
    guard: Condition | None = None
    when_all: tuple[str, ...] = ()
    after: float | None = None
    actions: list[Action] = field(default_factory=list)
    pos: SourcePos | None = None
    target_pos: SourcePos | None = None
    event_pos: SourcePos | None = None
    guard_pos: SourcePos | None = None

    @property
    def event_driven(self) -> bool:
        return self.event is not None or bool(self.when_all)

    def trigger(self) -> str:
        """How the transition was triggered, for the trace."""
        parts: list[str] = []
        if self.event is not None:
            parts.append(self.event)
        if self.when_all:
            parts.append(f"when_all[{', '.join(self.when_all)}]")
        if self.after is not None:
            parts.append(f"after {self.after:g} s")
        if self.guard is not None and not parts:
            parts.append(f"when {self.guard.text}")
        return " ".join(parts)


@dataclass(eq=False)
class State:
    """A state; add sub-states with :meth:`state`, transitions with :meth:`on` & co."""

    name: str
    machine: StateMachine
    parent: State | None = None
    initial: str | None = None
    final: bool = False
    #: an intended end: the machine rests here on purpose, its work done (raises nothing)
    end: bool = False
    entry: list[Action] = field(default_factory=list)
    exit: list[Action] = field(default_factory=list)
    do: list[Action] = field(default_factory=list)
    children: list[State] = field(default_factory=list)
    transitions: list[Transition] = field(default_factory=list)
    pos: SourcePos | None = None
    initial_pos: SourcePos | None = None

    @property
    def composite(self) -> bool:
        return bool(self.children)

    @property
    def is_root(self) -> bool:
        return self.parent is None

    def ancestors(self) -> list[State]:
        """This state and its ancestors up to the root, innermost first."""
        chain: list[State] = []
        state: State | None = self
        while state is not None:
            chain.append(state)
            state = state.parent
        return chain

    def path(self) -> str:
        return "/".join(s.name for s in reversed(self.ancestors()) if not s.is_root)

    # builder ------------------------------------------------------------------------------
    def state(
        self,
        name: str,
        *,
        initial: str | None = None,
        final: bool = False,
        end: bool = False,
        entry: Iterable[Action] = (),
        exit: Iterable[Action] = (),
        do: Iterable[Action] = (),
        pos: SourcePos | None = None,
    ) -> State:
        """Add and return a sub-state (the first one added is the initial one by default)."""
        child = State(
            name,
            self.machine,
            parent=self,
            initial=initial,
            final=final,
            end=end,
            entry=list(entry),
            exit=list(exit),
            do=list(do),
            pos=pos,
        )
        self.children.append(child)
        if self.initial is None:
            self.initial = name
        self.machine.register_state(child)
        return child

    def final_state(self, name: str = "Done", *, pos: SourcePos | None = None) -> State:
        """Add a final sub-state: entering it raises ``e_done``."""
        return self.state(name, final=True, pos=pos)

    def transition(
        self,
        target: str | None,
        *,
        event: str | None = None,
        guard: GuardLike = None,
        when_all: Sequence[str] = (),
        after: float | None = None,
        actions: Iterable[Action] = (),
        pos: SourcePos | None = None,
        target_pos: SourcePos | None = None,
        event_pos: SourcePos | None = None,
        guard_pos: SourcePos | None = None,
    ) -> Transition:
        """Add a transition (see the module docstring for the triggers)."""
        transition = Transition(
            self,
            target,
            event=event,
            guard=_guard(guard),
            when_all=tuple(when_all),
            after=None if after is None else float(after),
            actions=list(actions),
            pos=pos,
            target_pos=target_pos,
            event_pos=event_pos,
            guard_pos=guard_pos,
        )
        self.transitions.append(transition)
        return transition

    def on(self, event: str, target: str, **options: Any) -> Transition:
        """Transition to ``target`` on ``event``."""
        return self.transition(target, event=event, **options)

    def after(self, seconds: float, target: str, **options: Any) -> Transition:
        """Transition to ``target`` ``seconds`` after this state was entered."""
        return self.transition(target, after=seconds, **options)

    def when_all(self, events: Sequence[str], target: str, **options: Any) -> Transition:
        """Transition once all ``events`` arrived since this state was entered."""
        return self.transition(target, when_all=events, **options)

    def when(self, guard: GuardLike, target: str, **options: Any) -> Transition:
        """Transition at the first step at which ``guard`` holds."""
        return self.transition(target, guard=guard, **options)


class StateMachine:
    """A hierarchical FSM: build it in code, or load it from a skill file (``files.py``).

    Example::

        sm = StateMachine("composite_task")
        a = sm.state("A", entry=[Send("e_a")])
        a.after(2.0, "B")
        b = sm.state("B", initial="B1")
        b.state("B1").on("e_next", "B2")
        b.final_state("B2")
        b.on("e_done", "A")
        sm.on_any("e_emergency", "A")      # a root ("from anywhere") transition
    """

    def __init__(self, name: str, *, task: str | None = None) -> None:
        self.name = name
        #: the task (constraint-controller) its actions default to (task FSMs)
        self.task = task
        self.root = State(name, self)
        self.states: dict[str, State] = {}
        self.monitors: list[Monitor] = []
        #: events the user (or another program) may send; they need no raiser in the skills
        self.external_events: set[str] = set()
        self.external_pos: dict[str, SourcePos] = {}
        self.priority_events: set[str] = {EMERGENCY}
        #: extra entry actions of lifecycle states (``Configuring``, ``Stopping``, ...)
        self.lifecycle_actions: dict[str, list[Action]] = {}
        self.pos: SourcePos | None = None
        self._issues: list[Issue] = []

    def register_state(self, state: State) -> None:
        if state.name in self.states or state.name == "":
            other = self.states.get(state.name)
            where = f" (first at {other.pos})" if other is not None and other.pos else ""
            self._issues.append(Issue(f"duplicate state name {state.name!r}{where}", state.pos))
            return
        self.states[state.name] = state

    # builder --------------------------------------------------------------------------------
    @property
    def initial(self) -> str | None:
        return self.root.initial

    @initial.setter
    def initial(self, name: str | None) -> None:
        self.root.initial = name

    def state(self, name: str, **options: Any) -> State:
        """Add a top-level state (the first one is the initial one by default)."""
        return self.root.state(name, **options)

    def on_any(self, event: str, target: str, **options: Any) -> Transition:
        """A transition from anywhere (a root transition) on ``event``."""
        return self.root.transition(target, event=event, **options)

    def monitor(
        self,
        name: str,
        condition: str | Condition,
        raises: str,
        *,
        state: str | None = None,
        pos: SourcePos | None = None,
    ) -> Monitor:
        """Add a monitor raising ``raises`` (armed while ``state`` is active, or always)."""
        if isinstance(condition, str):
            condition = parse_condition(condition, allow_for=True)
        added = Monitor(name, condition, raises, state, pos)
        self.monitors.append(added)
        return added

    def external(self, *events: str) -> None:
        """Declare events sent from outside (by the user, ``--event``)."""
        self.external_events.update(events)

    def __getitem__(self, name: str) -> State:
        return self.states[name]

    def embed(self, parent: str, other: StateMachine) -> None:
        """Make ``other``'s states sub-states of ``parent`` (its root transitions and
        monitors without scope now belong to ``parent``; its task becomes their default)."""
        host = self.states[parent]
        for state in _walk(other.root):
            state.machine = self
            if other.task is not None:
                state.entry = [with_task(a, other.task) for a in state.entry]
                state.exit = [with_task(a, other.task) for a in state.exit]
                state.do = [with_task(a, other.task) for a in state.do]
                for transition in state.transitions:
                    transition.actions = [with_task(a, other.task) for a in transition.actions]
        for child in other.root.children:
            child.parent = host
            host.children.append(child)
        for state in _walk(other.root):
            if not state.is_root:
                self.register_state(state)
        host.initial = other.root.initial
        host.initial_pos = other.root.initial_pos
        for transition in other.root.transitions:
            transition.source = host
            host.transitions.append(transition)
        for item in other.monitors:
            scope = item.state if item.state is not None else parent
            self.monitors.append(Monitor(item.name, item.condition, item.event, scope, item.pos))
        self.external_events |= other.external_events
        self.priority_events |= other.priority_events
        self.external_pos.update(other.external_pos)
        self._issues.extend(other.build_issues())

    # checks ---------------------------------------------------------------------------------
    def build_issues(self) -> list[Issue]:
        """Problems found while the machine was built (duplicate state names)."""
        return list(self._issues)

    def check(self) -> list[Issue]:
        """Structural problems: duplicates, initial states, targets, triggers, reachability."""
        issues = list(self._issues)
        names = ", ".join(self.states) or "none"
        for state in _walk(self.root):
            label = "the FSM" if state.is_root else f"state {state.name!r}"
            if state.composite:
                child_names = [c.name for c in state.children]
                if state.initial is None:
                    issues.append(Issue(f"{label} has sub-states but no initial one", state.pos))
                elif state.initial not in child_names:
                    issues.append(
                        Issue(
                            f"unknown initial state {state.initial!r} of {label} "
                            f"(its sub-states: {', '.join(child_names)})",
                            state.initial_pos or state.pos,
                        )
                    )
            elif state.is_root:
                issues.append(Issue(f"FSM {self.name!r} has no states", self.pos))
            if state.final and (state.children or state.transitions):
                issues.append(
                    Issue(
                        f"final state {state.name!r} can have no sub-states or transitions",
                        state.pos,
                    )
                )
            for transition in state.transitions:
                issues.extend(self._check_transition(transition, names))
        for item in self.monitors:
            if item.state is not None and item.state not in self.states:
                issues.append(
                    Issue(
                        f"monitor {item.name!r}: unknown state {item.state!r} (states: {names})",
                        item.pos,
                    )
                )
        reachable = self.reachable()
        for state in _walk(self.root):
            if not state.is_root and state.name not in reachable:
                issues.append(
                    Issue(
                        f"state {state.name!r} is unreachable "
                        "(no transition or initial state leads to it)",
                        state.pos,
                    )
                )
        return issues

    def _check_transition(self, transition: Transition, names: str) -> list[Issue]:
        issues: list[Issue] = []
        source = "anywhere" if transition.source.is_root else repr(transition.source.name)
        if transition.target is None:
            issues.append(Issue(f"transition from {source} has no target", transition.pos))
        elif transition.target not in self.states:
            issues.append(
                Issue(
                    f"unknown state {transition.target!r} (target of a transition from {source}; "
                    f"states: {names})",
                    transition.target_pos or transition.pos,
                )
            )
        if not transition.event_driven and transition.after is None and transition.guard is None:
            issues.append(
                Issue(
                    f"transition from {source} has no trigger "
                    "(give event, when_all, after or guard)",
                    transition.pos,
                )
            )
        if transition.after is not None and transition.event_driven:
            issues.append(
                Issue(
                    f"transition from {source}: 'after' cannot be combined with events",
                    transition.pos,
                )
            )
        if transition.after is not None and not transition.after >= 0.0:
            issues.append(Issue(f"transition from {source}: 'after' must be ≥ 0 s", transition.pos))
        return issues

    def reachable(self) -> set[str]:
        """Names of the states an execution can reach from the initial configuration."""
        seen: set[str] = set()
        work: list[State] = [self.root]
        done: set[int] = set()
        while work:
            state = work.pop()
            if id(state) in done:
                continue
            done.add(id(state))
            if not state.is_root:
                seen.add(state.name)
            if state.parent is not None:
                work.append(state.parent)
            if state.composite and state.initial is not None:
                work.extend(c for c in state.children if c.name == state.initial)
            for transition in state.transitions:
                target = self.states.get(transition.target or "")
                if target is not None:
                    work.append(target)
        return seen

    def raised_events(self) -> set[str]:
        """Events this FSM can raise itself (send actions, monitors; e_done of final states)."""
        from studio.skills.actions import Send

        raised = {m.event for m in self.monitors}
        for state in _walk(self.root):
            if state.final:
                raised.add(DONE)
            for action in [*state.entry, *state.exit, *state.do]:
                if isinstance(action, Send):
                    raised.add(action.event)
            for transition in state.transitions:
                for action in transition.actions:
                    if isinstance(action, Send):
                        raised.add(action.event)
        return raised

    def used_events(self) -> list[tuple[str, SourcePos | None, Transition]]:
        """Every event a transition waits for, with where it is written."""
        used: list[tuple[str, SourcePos | None, Transition]] = []
        for state in _walk(self.root):
            for transition in state.transitions:
                if transition.event is not None:
                    used.append(
                        (transition.event, transition.event_pos or transition.pos, transition)
                    )
                for name in transition.when_all:
                    used.append((name, transition.event_pos or transition.pos, transition))
        return used

    def all_actions(self) -> list[tuple[Action, str]]:
        """Every action with a description of where it runs."""
        found: list[tuple[Action, str]] = []
        for state in _walk(self.root):
            for kind, actions in (("entry", state.entry), ("exit", state.exit), ("do", state.do)):
                found.extend((a, f"{kind} of {state.name!r}") for a in actions)
            for transition in state.transitions:
                found.extend((a, f"transition of {state.name!r}") for a in transition.actions)
        return found


def _walk(state: State) -> list[State]:
    """``state`` and all its descendants, in document order."""
    found = [state]
    for child in state.children:
        found.extend(_walk(child))
    return found
