"""The command queue: the only way requests, the 3D view and skills reach a running engine.

A :class:`Command` is a function of the engine's owner (the runner) plus a future for its
result. Anyone may :meth:`CommandQueue.submit` from any thread; only the runner thread
executes commands, between two ticks, so engine state is never touched concurrently and
the control thread never waits on a client: it drains what is there and moves on.
"""

from __future__ import annotations

import pickle
import queue
import threading
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from backend.runner import Runner

#: What a command does, run in the runner thread with the runner as argument.
Action = Callable[["Runner"], Any]
#: Work a command needs done before it reaches the runner, outside the control thread but
#: in the process that owns the engine (models loaded, skills prepared, an application
#: built); its result is handed to the command's action as a second argument.
Prepare = Callable[["Runner"], Any]


class CommandError(Exception):
    """A command was refused (bad state, unknown name, invalid value).

    Attributes:
        code: a short machine-readable reason (``conflict``, ``not_found``, ``invalid``).
        path: where in the request the problem is (``kp``, ``tasks.CC_TraceLine``), or "".
    """

    def __init__(self, message: str, *, code: str = "invalid", path: str = "") -> None:
        super().__init__(message)
        self.code = code
        self.path = path

    def __reduce__(self) -> tuple[Any, ...]:
        """Pickled with its code and path (it crosses to the web process)."""
        return (_command_error, (str(self), self.code, self.path))


def _command_error(message: str, code: str, path: str) -> CommandError:
    return CommandError(message, code=code, path=path)


def wire_safe(error: BaseException) -> BaseException:
    """``error`` if it survives a pickle round trip (it can be sent to another process),
    else a :class:`CommandError` with its type and message (code ``invalid``)."""
    try:
        pickle.loads(pickle.dumps(error, protocol=pickle.HIGHEST_PROTOCOL))
    except Exception:
        return CommandError(f"{type(error).__name__}: {error}")
    return error


@dataclass(slots=True)
class Command:
    """One action for the runner and the future that receives its result (or exception)."""

    name: str
    action: Action
    future: Future[Any] = field(default_factory=Future)

    def execute(self, runner: Runner, then: Callable[[], None]) -> None:
        """Run the action on ``runner`` (unless the future was cancelled), call ``then``
        (the runner publishes: the caller reads the new state from the latest frame),
        and give the future the result or the exception."""
        future = self.future
        if not future.set_running_or_notify_cancel():
            return
        try:
            result: Any = self.action(runner)
        except BaseException as error:  # the future carries it to the caller
            then()
            future.set_exception(error)
        else:
            then()
            future.set_result(result)


def submit_prepared(
    commands: CommandQueue, name: str, action: Callable[[Runner, Any], Any], prepare: Prepare,
    runner: Runner,
) -> Future[Any]:
    """Run ``prepare(runner)`` in a thread of its own, then queue ``action(runner, prepared)``;
    the returned future is the action's (or carries prepare's exception)."""
    outer: Future[Any] = Future()

    def relay(inner: Future[Any]) -> None:
        if inner.cancelled():
            outer.cancel()
        elif (error := inner.exception()) is not None:
            outer.set_exception(error)
        else:
            outer.set_result(inner.result())

    def work() -> None:
        if not outer.set_running_or_notify_cancel():
            return
        try:
            prepared = prepare(runner)
        except BaseException as error:  # the future carries it to the caller
            outer.set_exception(error)
            return
        commands.submit(name, lambda r: action(r, prepared)).add_done_callback(relay)

    threading.Thread(target=work, name=f"itasc-prepare-{name}", daemon=True).start()
    return outer


class CommandQueue:
    """An unbounded, thread-safe FIFO of commands (submitters never block).

    Bounded in practice by the clients: every REST request waits for its own command.
    """

    def __init__(self) -> None:
        self._queue: queue.SimpleQueue[Command] = queue.SimpleQueue()

    def submit(self, name: str, action: Action) -> Future[Any]:
        """Queue ``action``; returns the future of its result."""
        command = Command(name, action)
        self._queue.put(command)
        return command.future

    def get(self, timeout: float) -> Command | None:
        """The next command, waiting at most ``timeout`` seconds (None when there is none)."""
        try:
            return self._queue.get(timeout=timeout)
        except queue.Empty:
            return None

    def get_nowait(self) -> Command | None:
        """The next command if one is waiting, else None (never blocks)."""
        try:
            return self._queue.get_nowait()
        except queue.Empty:
            return None

    def refuse_waiting(self, error: BaseException) -> None:
        """Fail every waiting command's future with ``error`` (a shutdown)."""
        while (command := self.get_nowait()) is not None:
            command.future.set_exception(error)

    def __len__(self) -> int:
        return self._queue.qsize()
