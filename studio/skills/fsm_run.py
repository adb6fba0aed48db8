"""The interpreter of one hierarchical state machine (:class:`MachineRun`): run to
completion, the semantics of :mod:`studio.skills.fsm`; its run state can be taken and given
back (:meth:`MachineRun.snapshot`, :meth:`MachineRun.restore`)."""

from __future__ import annotations

from collections.abc import Callable

from studio.skills.actions import Action
from studio.skills.errors import SkillError
from studio.skills.fsm import DONE, TIME_EPSILON, State, StateMachine, Transition
from studio.skills.run_state import MachineSnapshot, TraceEntry

__all__ = ["MachineRun", "TraceEntry"]


class _StateEnv:
    """The :class:`Env` of guards and monitors."""

    __slots__ = ("_signal", "time", "time_in_state")

    def __init__(
        self, signal: Callable[[str, str], float], time: float, time_in_state: float
    ) -> None:
        self._signal = signal
        self.time = time
        self.time_in_state = time_in_state

    def signal(self, kind: str, name: str) -> float:
        return self._signal(kind, name)


class MachineRun:
    """The interpreter of one :class:`StateMachine` (its active states and event memory).

    ``run_action(action, now, source)`` executes actions, ``signal(kind, name)`` reads
    monitored values, ``raise_local(name, source)`` queues an event for this machine only
    (``e_done``), ``record(entry)`` receives the trace.
    """

    def __init__(
        self,
        machine: StateMachine,
        level: str,
        *,
        run_action: Callable[[Action, float, str], None],
        signal: Callable[[str, str], float],
        raise_local: Callable[[str, str], None],
        record: Callable[[TraceEntry], None],
    ) -> None:
        self.machine = machine
        self.level = level
        self._run_action = run_action
        self._signal = signal
        self._raise_local = raise_local
        self._record = record
        #: active states from the root (index 0) to the innermost one
        self.chain: list[State] = []
        self.entered_at: dict[int, float] = {}
        self.memory: dict[int, set[str]] = {}
        #: a serial number of the current visit of each active state (monitors re-arm on it)
        self.visit: dict[int, int] = {}
        self._visits = 0
        self.started = False
        #: the active states that have time or guard-only transitions, innermost first, with
        #: those transitions in document order (rebuilt when the active states change; the
        #: machine itself is not changed once it runs)
        self._timed: list[tuple[State, tuple[Transition, ...]]] | None = None

    @property
    def active(self) -> list[str]:
        """Names of the active states, outermost first."""
        return [s.name for s in self.chain[1:]]

    def is_active(self, name: str) -> bool:
        return any(s.name == name for s in self.chain[1:])

    def skill_end(self) -> tuple[str, bool] | None:
        """Where the machine's skill states rest: the path of the innermost active state
        below the level's ``Running`` state (the skill file's states) and whether it is done
        (that state or one around it is final or an intended end, ``end``); None when no
        skill state is active (a lifecycle state such as Configuring or Stopped)."""
        if len(self.chain) < 3 or self.chain[1].name != "Running":
            return None
        part = self.chain[2:]
        names = "/".join(s.name for s in part)
        return names, any(s.final or s.end for s in part)

    def time_in(self, state: State, now: float) -> float:
        return now - self.entered_at.get(id(state), now)

    def env(self, state: State | None, now: float) -> _StateEnv:
        since = self.time_in(state, now) if state is not None else self.time_in(self.chain[-1], now)
        return _StateEnv(self._signal, now, since)

    def start(self, now: float) -> None:
        """Enter the root and its initial states."""
        if self.started:
            return
        self.started = True
        root = self.machine.root
        self.chain = [root]
        self._timed = None
        self.entered_at[id(root)] = now
        self.memory[id(root)] = set()
        self.visit[id(root)] = 0
        entered = self._enter_initials(root, now)
        target = entered[-1] if entered else root.name
        self._record(
            TraceEntry(
                now, self.level, self.machine.name, "start", None, target, (), tuple(entered)
            )
        )

    # events ---------------------------------------------------------------------------------
    def handle(self, event: str, now: float, *, priority: bool = False) -> bool:
        """Handle one event (run to completion); True when a transition fired."""
        if not self.started:
            return False
        for state in self.chain:
            self.memory[id(state)].add(event)
        order = self.chain if priority else list(reversed(self.chain))
        for state in order:
            for transition in state.transitions:
                if not transition.event_driven:
                    continue
                if transition.event is not None:
                    if transition.event != event:
                        continue
                elif event not in transition.when_all:
                    continue
                if self._enabled(transition, now):
                    self.fire(transition, now, transition.trigger())
                    return True
        return False

    def time_step(self, now: float) -> bool:
        """Fire the first enabled time or guard-only transition (innermost first)."""
        if not self.started:
            return False
        timed_states = self._timed
        if timed_states is None:
            timed_states = []
            for state in reversed(self.chain):
                timed = tuple(t for t in state.transitions if not t.event_driven)
                if timed:
                    timed_states.append((state, timed))
            self._timed = timed_states
        for state, timed in timed_states:
            for transition in timed:
                if transition.after is not None and (
                    self.time_in(state, now) < transition.after - TIME_EPSILON
                ):
                    continue
                if self._enabled(transition, now):
                    self.fire(transition, now, transition.trigger())
                    return True
        return False

    def _enabled(self, transition: Transition, now: float) -> bool:
        source = transition.source
        if transition.when_all and not set(transition.when_all) <= self.memory[id(source)]:
            return False
        if source.is_root and transition.target is not None and self.is_active(transition.target):
            return False
        guard = transition.guard
        return guard is None or guard.evaluate(self.env(source, now))

    def do_actions(self, now: float) -> None:
        """Run the do-actions of the active states, outermost first."""
        for state in self.chain[1:]:
            for action in state.do:
                self._run_action(action, now, f"{self.machine.name}:{state.name}")

    # firing ---------------------------------------------------------------------------------
    def fire(self, transition: Transition, now: float, trigger: str) -> None:
        source = transition.source
        if transition.target is None or transition.target not in self.machine.states:
            raise SkillError(f"transition from {source.name!r} has no valid target")
        target = self.machine.states[transition.target]
        domain = self._domain(source, target)
        exited: list[str] = []
        self._timed = None
        while self.chain[-1] is not domain:
            state = self.chain.pop()
            for action in state.exit:
                self._run_action(action, now, f"{self.machine.name}:{state.name}")
            self.memory.pop(id(state), None)
            self.entered_at.pop(id(state), None)
            self.visit.pop(id(state), None)
            exited.append(state.name)
        label = f"{self.machine.name}:{'*' if source.is_root else source.name}->{target.name}"
        for action in transition.actions:
            self._run_action(action, now, label)
        entered: list[str] = []
        for state in reversed(target.ancestors()[: target.ancestors().index(domain)]):
            self._enter(state, now)
            entered.append(state.name)
        entered.extend(self._enter_initials(target, now))
        self._record(
            TraceEntry(
                now,
                self.level,
                self.machine.name,
                trigger,
                None if source.is_root else source.name,
                target.name,
                tuple(exited),
                tuple(entered),
            )
        )

    @staticmethod
    def _domain(source: State, target: State) -> State:
        """The innermost state that the transition neither exits nor enters."""
        if source.is_root:
            return source
        target_ancestors = {id(s) for s in target.ancestors()[1:]}
        for state in source.ancestors()[1:]:
            if id(state) in target_ancestors:
                return state
        return source.machine.root

    def _enter(self, state: State, now: float) -> None:
        self.chain.append(state)
        self._timed = None
        self.entered_at[id(state)] = now
        self.memory[id(state)] = set()
        self._visits += 1
        self.visit[id(state)] = self._visits
        for action in state.entry:
            self._run_action(action, now, f"{self.machine.name}:{state.name}")
        if state.final:
            self._raise_local(DONE, f"{self.machine.name}:{state.name}")

    def _enter_initials(self, state: State, now: float) -> list[str]:
        entered: list[str] = []
        while state.composite:
            child = next((c for c in state.children if c.name == state.initial), None)
            if child is None:
                raise SkillError(f"state {state.name!r} has no valid initial sub-state")
            self._enter(child, now)
            entered.append(child.name)
            state = child
        return entered

    # ---------------------------------------------------------------------- run state
    def snapshot(self) -> MachineSnapshot:
        """This machine's run state (active states root first, entry times, event
        memory, visit serials)."""
        chain = self.chain
        return MachineSnapshot(
            name=self.machine.name,
            started=self.started,
            active=tuple(s.name for s in chain[1:]),
            entered_at=tuple(self.entered_at[id(s)] for s in chain),
            memory=tuple(frozenset(self.memory[id(s)]) for s in chain),
            visit=tuple(self.visit[id(s)] for s in chain),
            visits=self._visits,
        )

    def restore(self, saved: MachineSnapshot) -> None:
        """Continue the run of ``saved`` (a snapshot of a machine with the same states);
        raises :class:`SkillError` when a state it names is not where it was."""
        chain: list[State] = []
        if saved.started:
            chain = [self.machine.root]
            for name in saved.active:
                state = self.machine.states.get(name)
                if state is None or state.parent is not chain[-1]:
                    raise SkillError(f"machine {self.machine.name!r} has no state {name!r} "
                                     f"under {chain[-1].name!r}: the skills changed")
                chain.append(state)
        self._timed = None
        self._visits = saved.visits
        self.started = saved.started
        self.chain = chain
        self.entered_at = {id(s): t for s, t in zip(chain, saved.entered_at, strict=True)}
        self.memory = {id(s): set(m) for s, m in zip(chain, saved.memory, strict=True)}
        self.visit = {id(s): v for s, v in zip(chain, saved.visit, strict=True)}

