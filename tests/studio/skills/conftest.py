"""Fixtures of the skills tests: a recording context and started supervisors."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import pytest

from studio.skills import Call, RecordingContext, StateMachine, Supervisor

DATA = Path(__file__).resolve().parent / "data"


class Log:
    """Collects notes written by :meth:`note` actions, in the order they run."""

    def __init__(self) -> None:
        self.items: list[str] = []

    def note(self, text: str) -> Call:
        def write(context: object) -> None:
            self.items.append(text)

        return Call(fn=write)

    def clear(self) -> None:
        self.items.clear()


@pytest.fixture
def log() -> Log:
    return Log()


@pytest.fixture
def ctx() -> RecordingContext:
    return RecordingContext()


Factory = Callable[..., Supervisor]


@pytest.fixture
def running(ctx: RecordingContext) -> Factory:
    """``running(composite, tasks)``: a configured and started supervisor at time 0."""

    def make(
        composite: StateMachine | None = None, tasks: Sequence[StateMachine] = ()
    ) -> Supervisor:
        supervisor = Supervisor(ctx, composite, tasks)
        supervisor.configure()
        supervisor.start()
        return supervisor

    return make


def run_until(
    supervisor: Supervisor, ctx: RecordingContext, t_end: float, dt: float = 0.01
) -> None:
    """Step from ``ctx.now`` to ``t_end`` (inclusive) every ``dt`` seconds."""
    steps = round((t_end - ctx.now) / dt)
    start = ctx.now
    for k in range(1, steps + 1):
        ctx.now = start + k * dt
        supervisor.step(ctx.now)
