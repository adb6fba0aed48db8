"""A live frame's message on the loop process's pipe, encoded in pieces.

A laser_tracing frame pickles to about 8.5 kB with 72 arrays: 100 µs back to back, 300–
400 µs in the live loop (cold caches), more than the time a 1 kHz tick leaves before the
next slot. :class:`FrameEncoding` therefore encodes a frame one piece at a time: each CC's
:class:`~studio.snapshot.TaskSnapshot` and each robot's link poses apart, then the rest of
the frame (the *envelope*: the frame with those fields emptied); the control thread does
as many pieces as fit after each tick (:class:`backend.loop_link.ChildLink`).

The message is ``("frame", envelope, pieces, robots)``: ``envelope`` and each of ``pieces``
(the CCs' in order, then the robots' link poses in the order of ``robots``) are pickles
with arrays as raw bytes (dtype, shape; about half the time of numpy's own reduction for
so many small arrays). :func:`decode_frame` puts the frame back together (arrays arrive
read-only).
"""

from __future__ import annotations

import dataclasses
import io
import pickle
import time
from typing import Any

import numpy as np

from backend.state import LiveFrame

__all__ = ["PROTOCOL", "FrameEncoding", "decode_frame", "encode_frame"]

PROTOCOL = pickle.HIGHEST_PROTOCOL


def _array(data: bytes, dtype: str, shape: tuple[int, ...]) -> np.ndarray[Any, Any]:
    return np.frombuffer(data, dtype=dtype).reshape(shape)


class _FramePickler(pickle.Pickler):
    """Pickles numpy arrays as raw bytes, dtype and shape."""

    def reducer_override(self, obj: Any) -> Any:
        if type(obj) is np.ndarray:
            return _array, (obj.tobytes(), obj.dtype.str, obj.shape)
        return NotImplemented


def _dumps(obj: Any) -> bytes:
    buffer = io.BytesIO()
    _FramePickler(buffer, protocol=PROTOCOL).dump(obj)
    return buffer.getvalue()


class FrameEncoding:
    """One frame's message, encoded a piece per :meth:`step`: its CCs, its robots' link
    poses, then the envelope (:attr:`next_is_envelope`)."""

    def __init__(self, frame: LiveFrame) -> None:
        self.frame = frame
        snapshot = frame.snapshot
        self._robots = tuple(snapshot.link_poses)
        self._parts: tuple[Any, ...] = (*snapshot.tasks, *snapshot.link_poses.values())
        self._pieces: list[bytes] = []
        #: time [s] of the last piece, and of all pieces so far
        self.last_piece_s = 0.0
        self.seconds = 0.0

    @property
    def next_is_envelope(self) -> bool:
        """Whether the next step encodes the envelope (the last piece)."""
        return len(self._pieces) == len(self._parts)

    def step(self) -> bytes | None:
        """Encode the next piece; after the envelope, the whole message (else None)."""
        started = time.perf_counter()
        done = len(self._pieces)
        message: bytes | None = None
        if done < len(self._parts):
            self._pieces.append(_dumps(self._parts[done]))
        else:
            snapshot = dataclasses.replace(self.frame.snapshot, tasks=(), link_poses={})
            envelope = _dumps(dataclasses.replace(self.frame, snapshot=snapshot))
            message = pickle.dumps(("frame", envelope, self._pieces, self._robots),
                                   protocol=PROTOCOL)
        self.last_piece_s = time.perf_counter() - started
        self.seconds += self.last_piece_s
        return message

    def encode(self) -> bytes:
        """The rest of the message at once."""
        while (message := self.step()) is None:
            pass
        return message


def encode_frame(frame: LiveFrame) -> bytes:
    """A frame's whole message at once."""
    return FrameEncoding(frame).encode()


def decode_frame(message: tuple[Any, ...]) -> LiveFrame:
    """The frame of a ``("frame", envelope, pieces, robots)`` message."""
    _kind, envelope, pieces, robots = message
    frame: LiveFrame = pickle.loads(envelope)
    parts = [pickle.loads(piece) for piece in pieces]
    split = len(parts) - len(robots)
    snapshot = dataclasses.replace(frame.snapshot, tasks=tuple(parts[:split]),
                                   link_poses=dict(zip(robots, parts[split:], strict=True)))
    return dataclasses.replace(frame, snapshot=snapshot)
