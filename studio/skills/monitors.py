"""Monitors: declarative conditions that raise an event (``error(CC_x) < 0.001 for 0.5 s``).

A monitor is *armed* while its scope state is active (always, when it has no scope). Each
step it evaluates its condition; when the condition has held continuously for the ``for``
duration it raises its event **once**; it fires again only after the condition was false
(or its scope state was left and entered again). With no ``for`` it fires on the first step
the condition holds.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from studio.skills.errors import SourcePos
from studio.skills.expressions import Condition, Env, parse_condition

__all__ = ["Monitor", "MonitorState", "monitor"]

_EPS = 1e-9


@dataclass(frozen=True)
class Monitor:
    """Raise ``event`` when ``condition`` held for ``condition.duration`` seconds.

    ``state``: the name of the state whose activity arms the monitor (None: always armed).
    """

    name: str
    condition: Condition
    event: str
    state: str | None = None
    pos: SourcePos | None = field(default=None, compare=False, repr=False)


def monitor(name: str, condition: str, event: str, *, state: str | None = None) -> Monitor:
    """Build a monitor from condition text (Python API)."""
    return Monitor(name, parse_condition(condition, allow_for=True), event, state)


@dataclass
class MonitorState:
    """The run-time state of one monitor."""

    monitor: Monitor
    true_since: float | None = None
    fired: bool = False

    def reset(self) -> None:
        self.true_since = None
        self.fired = False

    def update(self, now: float, env: Env) -> bool:
        """Evaluate at time ``now``; True when the monitor fires now."""
        if not self.monitor.condition.evaluate(env):
            self.reset()
            return False
        if self.true_since is None:
            self.true_since = now
        if self.fired:
            return False
        if now - self.true_since >= self.monitor.condition.duration - _EPS:
            self.fired = True
            return True
        return False
