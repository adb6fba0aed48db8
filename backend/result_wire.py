"""A command's result on the loop process's pipe: what the child sends back for each
command (:class:`CommandResult`) and its message (:func:`encode_result`)."""

from __future__ import annotations

import pickle
from dataclasses import dataclass
from typing import Any

import cloudpickle  # type: ignore[import-untyped]

from backend.commands import CommandError, wire_safe
from backend.frame_wire import PROTOCOL, FrameEncoding
from studio.project.schema import ProjectSpec

__all__ = ["CommandResult", "encode_result"]


@dataclass(frozen=True)
class CommandResult:
    """A command's outcome on its way to the web process, after ``frames`` (the frames
    published before it that were still waiting)."""

    command_id: int
    ok: bool
    value: Any
    spec: ProjectSpec | None
    seconds: float
    frames: tuple[FrameEncoding, ...] = ()


def encode_result(result: CommandResult) -> bytes:
    """The ``("result", id, seconds, payload)`` message; ``payload`` is ``(ok, value,
    spec)`` pickled apart, so that the web side can refuse a value it cannot load (as a
    :class:`CommandError`) and still know whose it was. A value or exception that cannot
    be pickled becomes a :class:`CommandError` with its message here."""
    value = result.value if result.ok else wire_safe(result.value)
    try:
        payload: bytes = cloudpickle.dumps((result.ok, value, result.spec), protocol=PROTOCOL)
    except Exception as error:
        kind = "result" if result.ok else "error"
        payload = cloudpickle.dumps((False, CommandError(
            f"the command's {kind} cannot be sent from the control loop "
            f"({type(error).__name__}: {error}): {value!r:.200}"), result.spec),
            protocol=PROTOCOL)
    return pickle.dumps(("result", result.command_id, result.seconds, payload),
                        protocol=PROTOCOL)
