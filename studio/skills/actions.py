"""The safe action vocabulary of skills, and the executor that runs actions (with ramps).

Actions are plain data. Files can only name these kinds (``send``, ``activate``,
``deactivate``, ``set_weights``, ``set_gain``, ``set_setpoint``, ``start_generator``,
``stop_generator``); :class:`Call` runs a Python callable and exists only in the Python API.
``task=None`` means "the task of the task FSM this action belongs to" and is resolved when
the FSM is assembled (:func:`with_task`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from studio.skills.context import SkillContext
from studio.skills.errors import SkillError, SourcePos

__all__ = [
    "ACTION_KINDS",
    "Action",
    "ActionExecutor",
    "Activate",
    "Call",
    "Deactivate",
    "Ramp",
    "Send",
    "SetGain",
    "SetSetpoint",
    "SetWeights",
    "StartGenerator",
    "StopGenerator",
    "with_task",
]


@dataclass(frozen=True)
class Action:
    """Base of all actions; ``pos`` is where it was written (None when built in code)."""

    pos: SourcePos | None = field(default=None, kw_only=True, compare=False, repr=False)

    @property
    def task_name(self) -> str | None:
        return getattr(self, "task", None)


@dataclass(frozen=True)
class Send(Action):
    """Raise ``event`` (``e_done`` stays in the FSM that raised it; others go to all)."""

    event: str


@dataclass(frozen=True)
class Activate(Action):
    """``Wy_global := weight``, linearly over ``ramp`` seconds (0 = at once)."""

    task: str | None = None
    weight: float = 1.0
    ramp: float = 0.0


@dataclass(frozen=True)
class Deactivate(Action):
    """``Wy_global := 0``, linearly over ``ramp`` seconds (0 = at once)."""

    task: str | None = None
    ramp: float = 0.0


@dataclass(frozen=True)
class SetWeights(Action):
    """``Wy_local := weights`` (one, or one per output)."""

    task: str | None = None
    weights: tuple[float, ...] = (1.0,)


@dataclass(frozen=True)
class SetGain(Action):
    """``Kp := kp`` (one, or one per output)."""

    task: str | None = None
    kp: tuple[float, ...] = (1.0,)


@dataclass(frozen=True)
class SetSetpoint(Action):
    """Follow the constant setpoint ``value`` (one value per output)."""

    task: str | None = None
    value: tuple[float, ...] = ()


@dataclass(frozen=True)
class StartGenerator(Action):
    """(Re)start the trajectory generator; ``trajectory`` (a project ``trajectory:`` spec)
    replaces it when given."""

    task: str | None = None
    trajectory: Mapping[str, Any] | None = None


@dataclass(frozen=True)
class StopGenerator(Action):
    """Stop the generator: the desired values are held."""

    task: str | None = None


@dataclass(frozen=True)
class Call(Action):
    """Python API only: call ``fn(context)``. Skill files cannot express it."""

    fn: Callable[[SkillContext], None] = field(default=lambda context: None)


#: Action kinds a skill file may use, by their key in the file.
ACTION_KINDS: dict[str, type[Action]] = {
    "send": Send,
    "activate": Activate,
    "deactivate": Deactivate,
    "set_weights": SetWeights,
    "set_gain": SetGain,
    "set_setpoint": SetSetpoint,
    "start_generator": StartGenerator,
    "stop_generator": StopGenerator,
}


def with_task(action: Action, task: str | None) -> Action:
    """``action`` with its missing task filled in by ``task``."""
    if task is not None and hasattr(action, "task") and action.task_name is None:
        return dataclasses.replace(action, task=task)  # type: ignore[call-arg]
    return action


@dataclass
class Ramp:
    """A running ``Wy_global`` ramp: from ``start`` at ``start_time`` [s] to ``goal`` over
    ``duration`` [s]."""

    start_time: float
    duration: float
    start: float
    goal: float


class ActionExecutor:
    """Runs actions on a :class:`SkillContext`; owns the ``Wy_global`` ramps.

    A ramp started at time ``t0`` sets ``Wy_global(t) = w0 + (w1 − w0)·(t − t0)/T`` at every
    :meth:`advance` and ends with exactly ``w1`` at ``t ≥ t0 + T``. A new activation or
    deactivation of the same task replaces its ramp, starting from the current weight.
    """

    def __init__(self, context: SkillContext, raise_event: Callable[[str, str], None]) -> None:
        self.context = context
        self._raise = raise_event
        self.ramps: dict[str, Ramp] = {}

    def run(
        self,
        action: Action,
        now: float,
        source: str,
        raise_event: Callable[[str, str], None] | None = None,
    ) -> None:
        """Run ``action`` at time ``now``; ``source`` names where it runs (for the log)."""
        context = self.context
        task = action.task_name
        if hasattr(action, "task") and task is None:
            raise SkillError(f"{_where(action)}{type(action).__name__} names no task")
        try:
            if isinstance(action, Send):
                (raise_event or self._raise)(action.event, source)
            elif isinstance(action, Activate):
                self._weight(str(task), action.weight, action.ramp, now)
            elif isinstance(action, Deactivate):
                self._weight(str(task), 0.0, action.ramp, now)
            elif isinstance(action, SetWeights):
                context.set_weights(str(task), action.weights)
            elif isinstance(action, SetGain):
                kp = action.kp
                context.set_gain(str(task), kp[0] if len(kp) == 1 else kp)
            elif isinstance(action, SetSetpoint):
                context.set_setpoint(str(task), action.value)
            elif isinstance(action, StartGenerator):
                context.start_generator(str(task), action.trajectory)
            elif isinstance(action, StopGenerator):
                context.stop_generator(str(task))
            elif isinstance(action, Call):
                action.fn(context)
            else:
                raise SkillError(f"unknown action {action!r}")
        except SkillError as error:
            raise SkillError(f"{_where(action)}{source}: {error}") from error
        except ValueError as error:
            raise SkillError(f"{_where(action)}{source}: {error}") from error

    def _weight(self, task: str, goal: float, ramp: float, now: float) -> None:
        self.ramps.pop(task, None)
        if ramp <= 0.0:
            self.context.set_global_weight(task, goal)
            return
        start = self.context.global_weight(task)
        if start == goal:
            return
        self.ramps[task] = Ramp(now, ramp, start, goal)

    def advance(self, now: float) -> None:
        """Move every ramp to time ``now`` (called once per step)."""
        finished: list[str] = []
        for task, ramp in self.ramps.items():
            fraction = (now - ramp.start_time) / ramp.duration
            if fraction >= 1.0 - 1e-9:
                self.context.set_global_weight(task, ramp.goal)
                finished.append(task)
            elif fraction > 0.0:
                weight = ramp.start + (ramp.goal - ramp.start) * fraction
                self.context.set_global_weight(task, weight)
        for task in finished:
            del self.ramps[task]

    def cancel_ramp(self, task: str) -> None:
        self.ramps.pop(task, None)


def _where(action: Action) -> str:
    return f"{action.pos}: " if action.pos is not None else ""
