"""What the runner calls besides its application: the skills engine of a session and
the work its control thread does in its idle time."""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

from studio.spatial import FloatArray

__all__ = ["IdleWork", "SkillsHook"]


class SkillsHook(Protocol):
    """The skills engine of a session (``studio.skills.project.ProjectSkills``), called in
    the runner thread only."""

    def start(self) -> None:
        """Configure and start the FSMs (on the session's first ``start``)."""

    def tick(self) -> FloatArray:
        """One control tick with the FSMs (the application ticks while iTaSC runs)."""

    def post_event(self, name: str, source: str = "user") -> None:
        """Deliver an event to the FSMs; transitions happen on the next tick."""

    def active_states(self) -> tuple[str, ...]:
        """Names of the FSM states active now."""


class IdleWork(Protocol):
    """Work the control thread does itself in its idle time (no other thread then holds
    the GIL against a tick): called after every tick (and its publication) and, while
    not running, after commands."""

    def do_idle_work(self, time_left: Callable[[], float]) -> None:
        """Do what fits in ``time_left()`` [s] (asked again after each piece): the time
        until the control thread must start waiting for its next slot (infinite when not
        running). Must not block."""
