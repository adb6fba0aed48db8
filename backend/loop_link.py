"""The loop process's end of the pipe (:class:`ChildLink`): the ring where published
frames wait, their encoding in the control thread's idle time, and the sender thread that
alone writes to the pipe (the wire: :mod:`backend.loop_process`; a frame's message:
:mod:`backend.frame_wire`; a command's result: :mod:`backend.result_wire`)."""

from __future__ import annotations

import collections
import pickle
import queue
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import Any

from backend.commands import CommandError
from backend.frame_wire import PROTOCOL, FrameEncoding
from backend.record_period import recording_bucket
from backend.result_wire import CommandResult, encode_result
from backend.runner import Runner
from backend.state import LiveFrame
from studio.project.schema import ProjectSpec

#: Frames that may wait for the sender (32 ms at 125 Hz); the oldest are dropped, except
#: the first frame of each recording period (the run's recording keeps those).
MAX_PENDING_FRAMES = 4
#: Recording frames that may wait besides (64 × 40 ms: 2.5 s of simulated time); beyond,
#: the oldest is dropped too (a loop that cannot send for that long loses recording).
MAX_PENDING_RECORDED = 64
#: A frame that waited this long [s of the runner's clock] for the control thread's idle
#: time is *overdue*: a recording frame (or the newest) is then encoded by the sender
#: thread instead (a loop whose ticks leave no window must still have frames sent); an
#: overdue live frame with a newer one behind it is dropped (the newer one shows more,
#: and encoding it late would take the GIL from due ticks).
IDLE_WAIT_LIMIT_S = 0.045
#: The work of the sender and of the command reader (an overdue frame's pieces, a
#: result, a command's unpickling) waits at most this long [s] for the loop's idle time
#: (:meth:`Runner.wait_for_idle`), then is done anyway. Longer, a starved loop's sender
#: falls behind the recording (a frame every 40 ms) and the stream, which waits behind
#: it, grows seconds old (measured with 45 ms: docs/backend.md).
SENDER_IDLE_WAIT_S = 0.010
#: Put on the sender's queue by the control thread when a frame is overdue.
OVERDUE = b""
#: First guess [s] of a frame's encoding, before one was measured.
ENCODE_GUESS_S = 0.0003
#: First guess [s] of one piece of a frame's encoding (:class:`FrameEncoding`).
PIECE_GUESS_S = 0.00005
#: The control thread starts a piece when the time left holds this many times the
#: running mean of such pieces.
PIECE_FACTOR = 2.0
#: Encoded frames that may wait for the sender to write them; beyond, the control thread
#: leaves the frames in the ring (where the oldest are dropped: a slow web side).
MAX_QUEUED_FRAMES = 2
#: The sender reports its figures (``("link", {...})``) every this many frames.
LINK_REPORT_EVERY = 125

@dataclass(frozen=True)
class _Encoded:
    """A frame's message, encoded by the control thread."""

    data: bytes


@dataclass(frozen=True)
class _Waiting:
    """A published frame waiting to be encoded."""

    frame: LiveFrame
    #: whether the run's recording keeps it (the first of its recording period)
    recorded: bool
    #: when it was published [s] (the runner's clock)
    queued_s: float
    #: its message, as far as it is encoded
    encoding: FrameEncoding


# ------------------------------------------------------------------------ the child side
class ChildLink:
    """The child's end of the pipe: frames, results, commands; the sender thread.

    A published frame waits in a ring (the control thread only took the snapshot, as in
    one process) until the control thread encodes it itself, after a later tick when the
    time left before its next slot holds 1.5 × the encoding's running mean
    (:meth:`do_idle_work`, the runner's :class:`~backend.runner_hooks.IdleWork`): no other
    thread of the child then holds the GIL while a tick is due. The sender thread only
    writes encoded messages to the pipe (the write releases the GIL), woken by the control
    thread just before it sleeps. A frame that waited :data:`IDLE_WAIT_LIMIT_S` (ticks that
    leave no window) is overdue: a live frame with a newer one behind it is dropped
    (counted in :attr:`dropped_overdue` and :attr:`dropped_frames`), a recording frame or
    the newest is encoded by the sender thread instead, in the loop's idle time as far as
    :meth:`Runner.wait_for_idle` finds it.

    At most :data:`MAX_PENDING_FRAMES` frames wait: the oldest are dropped (the stream
    stays fresh), except the first frame of each recording period (:func:`~backend.
    record_period.recording_bucket`; up to :data:`MAX_PENDING_RECORDED` of them), which
    the web side's recorder keeps: a loaded machine delays the recording but leaves no
    hole in it. A command's result goes after the newest frame published before it (older
    waiting frames are dropped then, recording frames sent first), so the web side reads
    the state the command left. The ring's lock orders the frames: a frame is taken from
    it and its message queued for the sender in one step."""

    def __init__(self, conn: Connection, runner: Runner) -> None:
        self.conn = conn
        self.runner = runner
        self._outbox: queue.SimpleQueue[bytes | _Encoded | CommandResult | None] = \
            queue.SimpleQueue()
        #: waiting frames, oldest first
        self._frames: collections.deque[_Waiting] = collections.deque()
        self._last_bucket = -1
        self._lock = threading.Lock()
        self._overdue_asked = False
        #: frames encoded by the control thread and not written yet
        self._queued_frames = 0
        self._sent_spec: ProjectSpec = runner.spec
        #: the runner's clock [s]: a frame's wait is measured on it
        self.clock = runner.clock
        #: frames dropped (all reasons), and of them the overdue live frames
        self.dropped_frames = 0
        self.dropped_overdue = 0
        #: running mean [s] of a frame's encoding (all its pieces), frames encoded by the
        #: sender thread
        self.encode_mean_s = ENCODE_GUESS_S
        #: running means [s] of the control thread's pieces: [a CC or a robot, envelope]
        self.piece_mean_s = [PIECE_GUESS_S, 2.0 * PIECE_GUESS_S]
        self.encoded_by_sender = 0
        #: running mean [s] of a command's unpickling (in the main thread)
        self.load_mean_s = ENCODE_GUESS_S
        self.frames_sent = 0
        self._sender = threading.Thread(target=self._send_loop, name="itasc-loop-sender",
                                        daemon=True)

    def start(self) -> None:
        self._sender.start()

    def close(self) -> None:
        """Send what waits, then stop the sender."""
        self._outbox.put(None)
        self._sender.join(5.0)

    def send(self, message: tuple[Any, ...]) -> None:
        """Queue a message that must arrive (pickled here, in the caller's thread)."""
        self._outbox.put(pickle.dumps(message, protocol=PROTOCOL))

    # ------------------------------------------------------------ control thread: frames
    def frame_published(self, frame: LiveFrame) -> None:
        """The runner's publish listener (control thread): queue ``frame``."""
        bucket = recording_bucket(frame.snapshot.steps, frame.rate_hz)
        recorded = bucket != self._last_bucket
        self._last_bucket = bucket
        with self._lock:
            self._frames.append(_Waiting(frame, recorded, self.clock(),
                                         FrameEncoding(frame)))
            self._drop_over_limits()

    @property
    def waiting_frames(self) -> int:
        """Published frames not encoded yet."""
        return len(self._frames)

    def do_idle_work(self, time_left: Callable[[], float]) -> None:
        """Control thread, after a tick: encode the oldest waiting frame a piece at a
        time (:class:`FrameEncoding`) while ``time_left()`` holds :data:`PIECE_FACTOR` ×
        the running mean of such pieces and fewer than :data:`MAX_QUEUED_FRAMES` encoded
        frames wait for the sender (a sender that cannot write leaves the frames in the
        ring, where the oldest are dropped); drop the overdue live frames
        (:meth:`_drop_overdue_live`) and ask the sender thread to take over a frame that
        waited :data:`IDLE_WAIT_LIMIT_S` (a recording frame, or the newest). Never
        blocks."""
        if not self._lock.acquire(blocking=False):
            return
        try:
            frames = self._frames
            if frames:
                self._drop_overdue_live()
            while frames and self._queued_frames < MAX_QUEUED_FRAMES:
                encoding = frames[0].encoding
                kind = 1 if encoding.next_is_envelope else 0
                if time_left() < PIECE_FACTOR * self.piece_mean_s[kind]:
                    break
                message = encoding.step()
                self.piece_mean_s[kind] += 0.05 * (encoding.last_piece_s
                                                   - self.piece_mean_s[kind])
                if message is not None:
                    frames.popleft()
                    self._encoded(encoding)
                    self._queued_frames += 1
                    self._outbox.put(_Encoded(message))
            if frames and not self._overdue_asked \
                    and self.clock() - frames[0].queued_s >= IDLE_WAIT_LIMIT_S:
                self._overdue_asked = True
                self._outbox.put(OVERDUE)
        finally:
            self._lock.release()

    def _drop_over_limits(self) -> None:
        """Drop the oldest waiting frames beyond the limits (the lock held); the newest
        frame always stays (the live view shows it)."""
        frames = self._frames
        if len(frames) <= MAX_PENDING_FRAMES:
            return
        for index in range(len(frames) - 1):
            if not frames[index].recorded:
                del frames[index]
                self.dropped_frames += 1
                return
        if len(frames) > MAX_PENDING_RECORDED:
            frames.popleft()
            self.dropped_frames += 1

    def _drop_overdue_live(self) -> None:
        """Drop every live frame that waited :data:`IDLE_WAIT_LIMIT_S` and has a newer
        frame behind it (the lock held; the frames wait oldest first)."""
        frames = self._frames
        overdue = self.clock() - IDLE_WAIT_LIMIT_S
        index = 0
        while index < len(frames) - 1 and frames[index].queued_s <= overdue:
            if frames[index].recorded:
                index += 1
            else:
                del frames[index]
                self.dropped_frames += 1
                self.dropped_overdue += 1

    def _claim_for_result(self) -> tuple[FrameEncoding, ...]:
        """Every waiting recording frame and the newest one (the lock held; the others
        are dropped): they go before a command's result."""
        last = len(self._frames) - 1
        kept = tuple(waiting.encoding for index, waiting in enumerate(self._frames)
                     if waiting.recorded or index == last)
        self.dropped_frames += len(self._frames) - len(kept)
        self._frames.clear()
        return kept

    def _encode(self, encoding: FrameEncoding) -> bytes:
        """The rest of a frame's message (sender thread), each piece in the loop's idle
        time as far as :meth:`Runner.wait_for_idle` finds it within
        :data:`SENDER_IDLE_WAIT_S` for the whole."""
        give_up = time.perf_counter() + SENDER_IDLE_WAIT_S
        while True:
            kind = 1 if encoding.next_is_envelope else 0
            self.runner.wait_for_idle(PIECE_FACTOR * self.piece_mean_s[kind],
                                      limit_s=max(0.0, give_up - time.perf_counter()))
            if (data := encoding.step()) is not None:
                break
        self._encoded(encoding)
        return data

    def _encoded(self, encoding: FrameEncoding) -> None:
        """Count a frame's encoding time in the running mean."""
        self.encode_mean_s += 0.05 * (encoding.seconds - self.encode_mean_s)

    # ------------------------------------------------------------------- sender thread
    def _take_overdue(self, *, every: bool) -> FrameEncoding | None:
        """The oldest waiting frame if it waited :data:`IDLE_WAIT_LIMIT_S` (``every``:
        any) and no encoded message waits before it; the sender encodes it. Overdue live
        frames with a newer one behind them are dropped first: what the sender takes over
        is a recording frame or the newest."""
        with self._lock:
            if not self._frames or not self._outbox.empty():
                return None
            if not every:
                self._drop_overdue_live()
                if self.clock() - self._frames[0].queued_s < IDLE_WAIT_LIMIT_S:
                    return None
            return self._frames.popleft().encoding

    def _send_overdue(self, *, every: bool = False) -> None:
        """Encode and send the overdue frames (sender thread), in the loop's idle time as
        far as :meth:`Runner.wait_for_idle` finds it within :data:`SENDER_IDLE_WAIT_S`
        per frame."""
        self._overdue_asked = False
        while (frame := self._take_overdue(every=every)) is not None:
            self.encoded_by_sender += 1
            self._send_bytes(self._encode(frame))

    def _send_bytes(self, data: bytes) -> None:
        """Write one frame's message (and the link's figures every
        :data:`LINK_REPORT_EVERY` frames)."""
        self.conn.send_bytes(data)
        self.frames_sent += 1
        if self.frames_sent % LINK_REPORT_EVERY == 0:
            self.conn.send_bytes(pickle.dumps(("link", self.figures()), protocol=PROTOCOL))

    def figures(self) -> dict[str, float]:
        """The link's own figures: frames sent, dropped (all, and the overdue live ones)
        and encoded by the sender thread (overdue), the encoding's mean [s]."""
        return {"frames_sent": self.frames_sent, "dropped_frames": self.dropped_frames,
                "dropped_overdue": self.dropped_overdue,
                "encoded_by_sender": self.encoded_by_sender,
                "encode_mean_s": self.encode_mean_s}

    def _send_result(self, result: CommandResult) -> None:
        for frame in result.frames:
            self._send_bytes(self._encode(frame))
        self.runner.wait_for_idle(1.5 * self.encode_mean_s, limit_s=SENDER_IDLE_WAIT_S)
        self.conn.send_bytes(encode_result(result))

    def _send_loop(self) -> None:
        try:
            while (item := self._outbox.get()) is not None:
                if isinstance(item, _Encoded):
                    self._send_bytes(item.data)
                    with self._lock:
                        self._queued_frames -= 1
                elif isinstance(item, CommandResult):
                    self._send_result(item)
                elif item is OVERDUE:
                    self._send_overdue()
                else:
                    self.conn.send_bytes(item)
            while not self._outbox.empty():  # closing: what the control thread queued
                item = self._outbox.get()
                if isinstance(item, _Encoded):
                    self._send_bytes(item.data)
                elif isinstance(item, CommandResult):
                    self._send_result(item)
                elif item and item is not OVERDUE:
                    self.conn.send_bytes(item)
            self._send_overdue(every=True)
        except (OSError, EOFError, ValueError):  # the web process went away: the main
            return  # thread's read ends too, and the process with it

    # --------------------------------------------------------------------- commands
    def execute(self, command_id: int, name: str, payload: bytes) -> None:
        """Hand a command to the runner; its result goes back when it is done. The
        command is unpickled in the loop's idle time (1.5 × the running mean; waiting at
        most :data:`SENDER_IDLE_WAIT_S`)."""
        self.runner.wait_for_idle(1.5 * self.load_mean_s, limit_s=SENDER_IDLE_WAIT_S)
        started = time.perf_counter()
        try:
            action, prepare = pickle.loads(payload)
        except Exception as error:
            self._result(command_id, False, CommandError(
                f"the command {name!r} cannot be read in the control loop: {error}"), 0.0)
            return
        finally:
            self.load_mean_s += 0.2 * (time.perf_counter() - started - self.load_mean_s)
        timing = [0.0]

        def timed(runner: Runner, *prepared: Any) -> Any:
            started = time.perf_counter()
            try:
                return action(runner, *prepared)
            finally:
                timing[0] = time.perf_counter() - started

        def done(future: Future[Any]) -> None:
            error = future.exception()
            if error is not None:
                self._result(command_id, False, error, timing[0])
            else:
                self._result(command_id, True, future.result(), timing[0])

        self.runner.submit(name, timed, prepare).add_done_callback(done)

    def _result(self, command_id: int, ok: bool, value: Any, seconds: float) -> None:
        """Queue a command's result (and the runner's spec when the command changed it)
        after the frames waiting now; the sender thread encodes it (:func:`encode_result`)."""
        spec = self.runner.spec
        changed = spec if spec is not self._sent_spec else None
        self._sent_spec = spec
        with self._lock:
            self._outbox.put(CommandResult(command_id, ok, value, changed, seconds,
                                     self._claim_for_result()))

    def serve(self) -> None:
        """Read commands until ``shutdown`` or the web process closes the pipe."""
        while True:
            try:
                message = pickle.loads(self.conn.recv_bytes())
            except (EOFError, OSError):
                return
            if message[0] == "shutdown":
                return
            if message[0] == "command":
                self.execute(*message[1:])
