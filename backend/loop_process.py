"""The control loop in a process of its own: the child's side.

The web process (FastAPI, the 3D view's mirror, the stream encoders) and the control loop
used to share one interpreter lock: a web thread holding it made a tick wait (measured,
docs/backend.md "Real time: the loop and the web side"). Here the loop runs in a child
process started as a fresh interpreter (:func:`launch`: ``python -c``, one end of a socket pair
inherited; never ``fork`` from the threaded web process), which
builds the application and skills from the project itself
(:func:`backend.session_skills.build_studio_parts`) and runs the same :class:`Runner` —
its thread, deadlines, ``SCHED_FIFO`` with ``realtime``, pinned to the last CPU.

The wire (one duplex :func:`multiprocessing.Pipe`, each message one pickled tuple):

* web → child: ``("command", id, name, payload)`` (``payload``: ``cloudpickle`` of
  ``(action, prepare)``, executed as :meth:`Runner.submit` does), ``("shutdown",)``;
* child → web: ``("ready", info)`` once the runner thread has its scheduling,
  ``("failed", message)`` when the project cannot be built, ``("frame", LiveFrame)`` at
  every publication (encoded by the sender thread in the loop's idle time, arrays as raw
  bytes: :func:`encode_frame`; when the sender falls behind, the oldest waiting frames are
  dropped, so frames stay fresh), ``("link", figures)`` every :data:`LINK_REPORT_EVERY`
  frames, ``("result", id, ok, value, spec, seconds)`` per command (``spec``:
  the runner's project when the command changed it, else None; ``seconds``: the
  command's time in the control thread). A result or exception that cannot cross becomes
  a :class:`CommandError` with its message.

Frames wait for the child's sender thread (which alone writes to the pipe) in a ring of
:data:`MAX_PENDING_FRAMES` (never results are dropped), so the control thread never
blocks on the web side.
"""

from __future__ import annotations

import collections
import io
import os
import pickle
import queue
import socket
import subprocess
import sys
import threading
import time
from concurrent.futures import Future
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import cloudpickle  # type: ignore[import-untyped]
import numpy as np

from backend.commands import CommandError, wire_safe
from backend.realtime import (
    adopt_cpus,
    control_cpu,
    favour_control_thread,
    other_cpus,
    set_process_cpus,
)
from backend.record_period import recording_bucket
from backend.runner import Runner
from backend.session_skills import build_studio_parts
from backend.state import LiveFrame
from studio.project.schema import ProjectSpec

#: Frames that may wait for the sender (32 ms at 125 Hz); the oldest are dropped, except
#: the first frame of each recording period (the run's recording keeps those).
MAX_PENDING_FRAMES = 4
#: Recording frames that may wait besides (64 × 40 ms: 2.5 s of simulated time); beyond,
#: the oldest is dropped too (a loop that cannot send for that long loses recording).
MAX_PENDING_RECORDED = 64
#: Longest wait [s] of the sender for the loop's idle time before it encodes anyway (a
#: loop whose tick leaves no window must still have frames sent; measured at 1 kHz on
#: laser_tracing: 3 ms kept every frame and missed 8.9 % of the deadlines, 10 ms with 4
#: waiting frames dropped a third of them, the stream ~50 ms old, and missed 2.3 %).
IDLE_WAIT_LIMIT_S = 0.010
#: Put on the sender's queue for each published frame (the frame waits in the ring).
FRAME_TOKEN = b""
#: First guess [s] of a frame's encoding, before one was measured.
ENCODE_GUESS_S = 0.0003
#: The sender reports its figures (``("link", {...})``) every this many frames.
LINK_REPORT_EVERY = 125
PROTOCOL = pickle.HIGHEST_PROTOCOL


@dataclass(frozen=True)
class LoopConfig:
    """What the child needs to build and run the project."""

    project_dir: Path
    spec: ProjectSpec
    skill_renames: dict[str, str] = field(default_factory=dict)
    realtime: bool = False
    pin_cpu: bool = True
    lift_web_threads: bool = True
    scene_version: int = 0
    draw_chains: bool = False
    #: False: the web side keeps the skills off (their files failed the checks)
    skills_on: bool = True
    #: the web process's module search path: functions it sends by reference (defined in
    #: modules of its own, e.g. a test module) are found in the child too
    sys_path: tuple[str, ...] = ()
    #: the CPUs the web process started with (it may keep off the control CPU itself)
    cpus: frozenset[int] = frozenset()


# ------------------------------------------------------------------------------ frames
def _array(data: bytes, dtype: str, shape: tuple[int, ...]) -> np.ndarray[Any, Any]:
    return np.frombuffer(data, dtype=dtype).reshape(shape)


class _FramePickler(pickle.Pickler):
    """Pickles numpy arrays as raw bytes, dtype and shape (about half the time of
    numpy's own reduction for the many small arrays of a snapshot)."""

    def reducer_override(self, obj: Any) -> Any:
        if type(obj) is np.ndarray:
            return _array, (obj.tobytes(), obj.dtype.str, obj.shape)
        return NotImplemented


def encode_frame(frame: LiveFrame) -> bytes:
    """The ``("frame", frame)`` message (arrays arrive read-only)."""
    buffer = io.BytesIO()
    _FramePickler(buffer, protocol=PROTOCOL).dump(("frame", frame))
    return buffer.getvalue()


@dataclass(frozen=True)
class _Result:
    """A command's outcome on its way to the web process."""

    command_id: int
    ok: bool
    value: Any
    spec: ProjectSpec | None
    seconds: float


def encode_result(result: _Result) -> bytes:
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


# ------------------------------------------------------------------------ the child side
class ChildLink:
    """The child's end of the pipe: the sender thread, frames, results, commands.

    A published frame is handed to the sender thread as it is (the control thread only
    takes the snapshot, as in one process); the sender encodes it when the control
    thread's next tick is far enough away (:meth:`Runner.wait_for_idle` with 1.5 × the
    encoding's running mean, waiting at most :data:`IDLE_WAIT_LIMIT_S`), so the encoding
    falls in the loop's idle time. Frames wait in a ring of :data:`MAX_PENDING_FRAMES`:
    when the sender falls behind, the oldest are dropped (the stream stays fresh), except
    the first frame of each recording period (:func:`~backend.record_period.
    recording_bucket`; up to :data:`MAX_PENDING_RECORDED` of them), which the web side's
    recorder keeps: a loaded machine delays the recording but leaves no hole in it. A
    command's result goes after the newest frame published before it (older waiting
    frames are dropped then, recording frames sent first), so the web side reads the
    state the command left."""

    def __init__(self, conn: Connection, runner: Runner) -> None:
        self.conn = conn
        self.runner = runner
        self._outbox: queue.SimpleQueue[bytes | _Result | None] = queue.SimpleQueue()
        #: waiting frames, oldest first, each with whether the recording keeps it
        self._frames: collections.deque[tuple[LiveFrame, bool]] = collections.deque()
        self._last_bucket = -1
        self._lock = threading.Lock()
        self._sent_spec: ProjectSpec = runner.spec
        self.dropped_frames = 0
        #: running mean [s] of a frame's encoding (in the sender thread), frames encoded
        self.encode_mean_s = ENCODE_GUESS_S
        #: running mean [s] of a command's unpickling (in the main thread)
        self.load_mean_s = ENCODE_GUESS_S
        self.frames_sent = 0
        self._sender = threading.Thread(target=self._send_loop, name="itasc-loop-sender",
                                        daemon=True)

    def start(self) -> None:
        self._sender.start()

    def close(self) -> None:
        self._outbox.put(None)
        self._sender.join(5.0)

    def send(self, message: tuple[Any, ...]) -> None:
        """Queue a message that must arrive (pickled here, in the caller's thread)."""
        self._outbox.put(pickle.dumps(message, protocol=PROTOCOL))

    def frame_published(self, frame: LiveFrame) -> None:
        """The runner's publish listener (control thread): queue ``frame``."""
        bucket = recording_bucket(frame.snapshot.steps, frame.rate_hz)
        recorded = bucket != self._last_bucket
        self._last_bucket = bucket
        with self._lock:
            self._frames.append((frame, recorded))
            self._drop_over_limits()
        self._outbox.put(FRAME_TOKEN)

    def _drop_over_limits(self) -> None:
        """Drop the oldest waiting frames beyond the limits (the lock held); the newest
        frame always stays (the live view shows it)."""
        frames = self._frames
        if len(frames) <= MAX_PENDING_FRAMES:
            return
        for index in range(len(frames) - 1):
            if not frames[index][1]:
                del frames[index]
                self.dropped_frames += 1
                return
        if len(frames) > MAX_PENDING_RECORDED:
            frames.popleft()
            self.dropped_frames += 1

    def _next_frames(self, *, newest: bool) -> list[LiveFrame]:
        """The oldest waiting frame; with ``newest``, every waiting recording frame and
        the newest one (the others are dropped)."""
        with self._lock:
            if not self._frames:
                return []
            if not newest:
                return [self._frames.popleft()[0]]
            last = len(self._frames) - 1
            kept = [frame for index, (frame, recorded) in enumerate(self._frames)
                    if recorded or index == last]
            self.dropped_frames += len(self._frames) - len(kept)
            self._frames.clear()
            return kept

    def _send_frame(self, frame: LiveFrame) -> None:
        self.runner.wait_for_idle(1.5 * self.encode_mean_s, limit_s=IDLE_WAIT_LIMIT_S)
        started = time.perf_counter()
        data = encode_frame(frame)
        self.encode_mean_s += 0.05 * (time.perf_counter() - started - self.encode_mean_s)
        self.conn.send_bytes(data)
        self.frames_sent += 1
        if self.frames_sent % LINK_REPORT_EVERY == 0:
            self.conn.send_bytes(pickle.dumps(("link", self.figures()), protocol=PROTOCOL))

    def figures(self) -> dict[str, float]:
        """The link's own figures: frames sent and dropped, the encoding's mean [s]."""
        return {"frames_sent": self.frames_sent, "dropped_frames": self.dropped_frames,
                "encode_mean_s": self.encode_mean_s}

    def _send_loop(self) -> None:
        try:
            while (item := self._outbox.get()) is not None:
                if item is FRAME_TOKEN:
                    for frame in self._next_frames(newest=False):
                        self._send_frame(frame)
                elif isinstance(item, _Result):
                    for frame in self._next_frames(newest=True):
                        self._send_frame(frame)
                    self.runner.wait_for_idle(1.5 * self.encode_mean_s,
                                              limit_s=IDLE_WAIT_LIMIT_S)
                    self.conn.send_bytes(encode_result(item))
                else:
                    self.conn.send_bytes(item)
        except (OSError, EOFError, ValueError):  # the web process went away: the main
            return  # thread's read ends too, and the process with it

    # --------------------------------------------------------------------- commands
    def execute(self, command_id: int, name: str, payload: bytes) -> None:
        """Hand a command to the runner; its result goes back when it is done. The
        command is unpickled in the loop's idle time (1.5 × the running mean)."""
        self.runner.wait_for_idle(1.5 * self.load_mean_s, limit_s=IDLE_WAIT_LIMIT_S)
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
        """Queue a command's result (and the runner's spec when the command changed it);
        the sender thread encodes it (:func:`encode_result`)."""
        spec = self.runner.spec
        changed = spec if spec is not self._sent_spec else None
        self._sent_spec = spec
        self._outbox.put(_Result(command_id, ok, value, changed, seconds))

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


def _build_runner(config: LoopConfig) -> Runner:
    app, skills, _off = build_studio_parts(config.spec, config.project_dir,
                                           config.skill_renames)
    runner = Runner(app, config.spec, realtime=config.realtime,
                    skills=skills if config.skills_on else None)
    runner.pin_cpu, runner.lift_web_threads = config.pin_cpu, config.lift_web_threads
    runner.scene_version = config.scene_version
    runner.draw_chains = config.draw_chains
    return runner


#: The child's program: read the configuration from the inherited socket, then run.
CHILD_PROGRAM = "import sys; from backend.loop_process import main; main(int(sys.argv[1]))"


def launch(config: LoopConfig) -> tuple[subprocess.Popen[bytes], Connection]:
    """Start the loop process for ``config``; returns it and the web side's connection.

    A fresh interpreter (not a copy of the threaded web process, and no re-import of the
    web process's main module as ``multiprocessing``'s spawn does) that inherits one end
    of a socket pair; the configuration is its first message."""
    here, there = socket.socketpair()
    root = str(Path(__file__).resolve().parents[1])
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
    try:
        process = subprocess.Popen([sys.executable, "-c", CHILD_PROGRAM, str(there.fileno())],
                                   pass_fds=(there.fileno(),), env=env, close_fds=True)
    finally:
        there.close()
    conn = Connection(here.detach())
    conn.send_bytes(pickle.dumps(config, protocol=PROTOCOL))
    return process, conn


def main(fd: int) -> None:
    """The child's entry point: its end of the socket pair is file descriptor ``fd``."""
    conn = Connection(fd)
    try:
        config = pickle.loads(conn.recv_bytes())
    except (EOFError, OSError):
        return
    child_main(conn, config)


def child_main(conn: Connection, config: LoopConfig) -> None:
    """The child process: build, run the runner thread, serve commands, exit."""
    sys.path.extend(p for p in config.sys_path if p not in sys.path)
    adopt_cpus(config.cpus)
    favour_control_thread()
    cpu = control_cpu() if config.realtime and config.pin_cpu else None
    if cpu is not None:  # the child's helper threads keep off the control thread's CPU
        set_process_cpus(other_cpus(cpu))
    try:
        runner = _build_runner(config)
    except Exception as error:
        conn.send_bytes(pickle.dumps(("failed", f"{type(error).__name__}: {error}")))
        return
    link = ChildLink(conn, runner)
    runner.publish_listeners.append(link.frame_published)
    link.start()
    runner.start_thread()
    runner.scheduling_done.wait(30.0)
    link.send(("ready", {"pid": os.getpid(), "realtime_active": runner.realtime_active,
                         "control_cpu": runner.control_cpu}))
    runner.submit("publish", Runner.publish)  # the first frame, from the control thread
    try:
        link.serve()
    finally:
        runner.shutdown()
        link.close()


# ------------------------------------------------------------------ runner-side helpers
def set_draw_chains(runner: Runner, value: bool) -> None:
    """Runner action: whether the published snapshots carry the VKCs' joint frames."""
    runner.draw_chains = value

