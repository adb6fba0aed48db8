"""The protocol through which the FSMs act on an application, and two implementations.

The FSMs never touch the :class:`~studio.application.Application` directly: they call a
:class:`SkillContext`. :class:`ApplicationContext` implements it on an Application;
:class:`RecordingContext` is an in-memory stand-in for tests and previews that records every
call and returns signals from a dictionary.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

from studio.skills.errors import SkillError

if TYPE_CHECKING:
    from studio.application import Application
    from studio.tasks.constraint import ConstraintController

__all__ = ["ApplicationContext", "RecordingContext", "SkillContext"]


@runtime_checkable
class SkillContext(Protocol):
    """What the skills layer needs from the application (task = constraint-controller name).

    Ramps of ``Wy_global`` are run by the skills layer itself: it calls
    :meth:`set_global_weight` once per step with the ramp's current value.
    """

    def time(self) -> float:
        """The application's time [s]."""
        ...

    def signal(self, kind: str, name: str) -> float:
        """A monitored value: ``error``, ``y``, ``feature`` or ``joint`` of ``name``."""
        ...

    def global_weight(self, task: str) -> float:
        """The task's current ``Wy_global``."""
        ...

    def set_global_weight(self, task: str, weight: float) -> None:
        """Set ``Wy_global`` (0 = off); activation and its ramps go through this."""
        ...

    def set_weights(self, task: str, weights: Sequence[float]) -> None:
        """Set ``Wy_local`` (one weight, or one per output)."""
        ...

    def set_gain(self, task: str, kp: float | Sequence[float]) -> None:
        """Set the proportional gain ``Kp`` (one value, or one per output)."""
        ...

    def set_setpoint(self, task: str, value: Sequence[float]) -> None:
        """Replace the trajectory by a constant setpoint (one value per output)."""
        ...

    def start_generator(self, task: str, spec: Mapping[str, Any] | None) -> None:
        """(Re)start the task's trajectory generator, replaced by ``spec`` when given."""
        ...

    def stop_generator(self, task: str) -> None:
        """Stop the generator: desired values are held where they are."""
        ...

    def lifecycle(self, level: str, machine: str, state: str) -> None:
        """A lifecycle state (``Configuring`` … ``Stopped``, ``Emergency``) was entered."""
        ...


class ApplicationContext:
    """:class:`SkillContext` on an :class:`~studio.application.Application`.

    ``lifecycle("itasc", …, "Configuring")`` configures the application when it is not yet
    configured; ``Emergency`` at the iTaSC level switches every task off and stops every
    generator (the solver then commands zero joint velocities).
    """

    def __init__(self, app: Application) -> None:
        self.app = app

    def _cc(self, task: str) -> ConstraintController:
        try:
            return self.app.ccs[task]
        except KeyError:
            known = ", ".join(self.app.ccs) or "none"
            raise SkillError(f"unknown task {task!r} (constraint-controllers: {known})") from None

    def time(self) -> float:
        return float(self.app.time)

    def signal(self, kind: str, name: str) -> float:
        app = self.app
        if kind in ("error", "y"):
            cc_name, _, output = name.partition(".")
            cc = self._cc(cc_name)
            values = cc.error if kind == "error" else cc.y
            if not output:
                if kind == "y" and cc.dimension != 1:
                    raise SkillError(f"y({name}): name one output ({', '.join(cc.output_names)})")
                if kind == "error":
                    return math.sqrt(float(values @ values))
                return float(values[0])
            if output not in cc.output_names:
                raise SkillError(
                    f"{kind}({name}): CC {cc_name!r} has outputs {', '.join(cc.output_names)}"
                )
            return float(values[cc.output_names.index(output)])
        if kind == "feature":
            vkc_name, _, feature = name.partition(".")
            vkc = app.vkcs.get(vkc_name)
            if vkc is None or feature not in vkc.feature_names:
                raise SkillError(f"feature({name}): unknown VKC or feature coordinate")
            return float(vkc.feature_coordinates[vkc.feature_names.index(feature)])
        if kind == "joint":
            names = app.scene.joint_names()
            if name not in names or app.robots is None:
                raise SkillError(f"joint({name}): unknown joint (joints: {', '.join(names)})")
            return float(app.robots.q[names.index(name)])
        raise SkillError(f"unknown signal kind {kind!r}")

    def global_weight(self, task: str) -> float:
        return float(self._cc(task).wy_global)

    def set_global_weight(self, task: str, weight: float) -> None:
        cc = self._cc(task)
        if weight > 0.0:
            cc.activate(weight)
        else:
            cc.deactivate()

    def set_weights(self, task: str, weights: Sequence[float]) -> None:
        try:
            self._cc(task).set_weights(weights)
        except ValueError as error:
            raise SkillError(f"weights of {task!r}: {error}") from error

    def set_gain(self, task: str, kp: float | Sequence[float]) -> None:
        try:
            self._cc(task).set_gains(kp)
        except ValueError as error:
            raise SkillError(f"kp of {task!r}: {error}") from error

    def set_setpoint(self, task: str, value: Sequence[float]) -> None:
        try:
            self._cc(task).set_setpoint(self.app.time, value)
        except ValueError as error:
            raise SkillError(f"set_setpoint {task!r}: {error}") from error

    def start_generator(self, task: str, spec: Mapping[str, Any] | None) -> None:
        from studio.tasks.trajectories import trajectory_from_spec

        cc = self._cc(task)
        try:
            trajectory = None if spec is None else trajectory_from_spec(spec, cc.dimension)
            cc.start_trajectory(self.app.time, trajectory)
        except ValueError as error:
            raise SkillError(f"start_generator {task!r}: {error}") from error

    def stop_generator(self, task: str) -> None:
        self._cc(task).stop_trajectory()

    def lifecycle(self, level: str, machine: str, state: str) -> None:
        if level != "itasc":
            return
        if state == "Configuring" and not self.app.configured:
            self.app.configure()
        elif state == "Emergency":
            for cc in self.app.ccs.values():
                cc.deactivate()
                cc.stop_trajectory()


@dataclass
class RecordingContext:
    """An in-memory :class:`SkillContext`: records calls, reads signals from ``signals``.

    ``signals`` maps ``(kind, name)`` to a value (``("error", "CC_x")``); ``weights`` holds
    every task's ``Wy_global``; ``calls`` lists ``(method, args...)`` in call order (weight
    changes of ramps included).
    """

    now: float = 0.0
    signals: dict[tuple[str, str], float] = field(default_factory=dict)
    weights: dict[str, float] = field(default_factory=dict)
    calls: list[tuple[Any, ...]] = field(default_factory=list)

    def time(self) -> float:
        return self.now

    def signal(self, kind: str, name: str) -> float:
        try:
            return self.signals[(kind, name)]
        except KeyError:
            raise SkillError(f"no signal {kind}({name}) in the recording context") from None

    def global_weight(self, task: str) -> float:
        return self.weights.get(task, 0.0)

    def set_global_weight(self, task: str, weight: float) -> None:
        self.weights[task] = weight
        self.calls.append(("set_global_weight", task, weight))

    def set_weights(self, task: str, weights: Sequence[float]) -> None:
        self.calls.append(("set_weights", task, list(weights)))

    def set_gain(self, task: str, kp: float | Sequence[float]) -> None:
        self.calls.append(("set_gain", task, kp if isinstance(kp, float | int) else list(kp)))

    def set_setpoint(self, task: str, value: Sequence[float]) -> None:
        self.calls.append(("set_setpoint", task, list(value)))

    def start_generator(self, task: str, spec: Mapping[str, Any] | None) -> None:
        self.calls.append(("start_generator", task, None if spec is None else dict(spec)))

    def stop_generator(self, task: str) -> None:
        self.calls.append(("stop_generator", task))

    def lifecycle(self, level: str, machine: str, state: str) -> None:
        self.calls.append(("lifecycle", level, machine, state))

    def of(self, method: str) -> list[tuple[Any, ...]]:
        """The recorded calls of ``method`` (without the method name)."""
        return [call[1:] for call in self.calls if call[0] == method]
