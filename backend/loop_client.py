"""The web process's end of the control loop process (:mod:`backend.loop_process`).

:class:`LoopProcess` has the part of :class:`backend.runner.Runner`'s interface that the
web side uses (``submit`` → future, ``latest``, ``published``, ``alive``, ``spec``,
``scene_version``, ``event_log``, ``stats``, ``draw_chains``, ``publish_listeners``,
``idle_wait``, ``shutdown``, ``realtime_active``, ``control_cpu``), so a
:class:`~backend.session.Session` drives either. Commands are ``cloudpickle``-d over the
pipe; one reader thread resolves their futures and takes the published frames (the
publish listeners, e.g. the run recorder, are called there).

``app`` is a *twin*: an application built from the same spec in this process and never
ticked, for what the web side reads of the structure (names, units, links, shapes); the
session applies each structural edit to it after the child did. Live state (q, poses,
distances, the CCs' values) comes from the frames. The web process has its own
interpreter lock now, so :meth:`idle_wait` is 0 and :meth:`wait_for_idle` returns at once.
"""

from __future__ import annotations

import collections
import dataclasses
import itertools
import logging
import pickle
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any, Literal

import cloudpickle  # type: ignore[import-untyped]

from backend.commands import CommandError, Prepare
from backend.frame_wire import decode_frame
from backend.loop_process import LoopConfig, launch, set_draw_chains
from backend.realtime import other_cpus, set_process_cpus, start_cpus
from backend.runner import EVENT_LOG_SIZE, Runner, SkillsHook
from backend.state import ErrorInfo, EventRecord, LiveFrame, RunState, TickStatistics
from studio.application import Application
from studio.project.schema import ProjectSpec
from studio.snapshot import SnapshotTaker

logger = logging.getLogger(__name__)

#: Where the control loop runs: a thread of this process, or a process of its own.
LoopMode = Literal["thread", "process"]

#: How long the child may take to import, build the project and report ready [s].
START_TIMEOUT_S = 180.0
#: Commands' times in the control thread kept (name, seconds), newest last.
COMMAND_TIMES_KEPT = 200


class LoopProcess:
    """A :class:`~backend.runner.Runner` in a child process, seen from the web process.

    Args:
        project_dir: the project folder (the child builds the project from it).
        spec: the project as it runs.
        app: the twin application, built from ``spec`` here (never ticked).
        skills: the skills built on the twin (what the web side describes of them), or None.
        realtime: real-time scheduling of the child's control thread; the web process then
            keeps off its CPU.
        skill_renames: CC/VKC renames the skills run with (see ``Session.skill_renames``).
        scene_version: the first frame's scene version.
    """

    has_twin = True

    def __init__(
        self, project_dir: Path, spec: ProjectSpec, app: Application, *,
        skills: SkillsHook | None = None, realtime: bool = False,
        skill_renames: dict[str, str] | None = None, scene_version: int = 0,
    ) -> None:
        self.project_dir = project_dir
        self.spec = spec
        self.app = app
        self.skills = skills
        self.realtime = realtime
        self.skill_renames = dict(skill_renames or {})
        self.pin_cpu = True
        self.lift_web_threads = True
        self.realtime_active = False
        self.control_cpu: int | None = None
        self.pid: int | None = None
        self.publish_listeners: list[Callable[[LiveFrame], None]] = []
        self.published = threading.Event()
        self.event_log: tuple[EventRecord, ...] = ()
        self._events: collections.deque[EventRecord] = collections.deque(maxlen=EVENT_LOG_SIZE)
        #: (command name, its time in the child's control thread [s]), newest last
        self.command_times_s: collections.deque[tuple[str, float]] = collections.deque(
            maxlen=COMMAND_TIMES_KEPT)
        #: the child's link figures (frames sent, dropped, encoding mean [s])
        self.link_figures: dict[str, float] = {}
        self._draw_chains = False
        self._ids = itertools.count(1)
        self._futures: dict[int, tuple[str, Future[Any]]] = {}
        self._lock = threading.Lock()
        self._send_lock = threading.Lock()
        self._conn: Connection | None = None
        self._process: subprocess.Popen[bytes] | None = None
        self._reader: threading.Thread | None = None
        self._closing = False
        self._dead = False
        #: the web process keeps off the control thread's CPU (with ``realtime``)
        self._kept_off = False
        self.latest: LiveFrame | None = _twin_frame(app, spec, scene_version)

    # ---------------------------------------------------------------------- read side
    @property
    def state(self) -> RunState:
        assert self.latest is not None
        return self.latest.state

    @property
    def stats(self) -> TickStatistics:
        """The child's deadline statistics (from the latest frame)."""
        assert self.latest is not None
        return self.latest.stats

    @property
    def scene_version(self) -> int:
        assert self.latest is not None
        return self.latest.scene_version

    @property
    def alive(self) -> bool:
        """Whether the child runs and answers."""
        return (self._process is not None and not self._dead
                and self._process.poll() is None)

    @property
    def ended(self) -> bool:
        """Whether the child was started and ended without being asked to (it died)."""
        return self._process is not None and not self._closing and not self.alive

    @property
    def draw_chains(self) -> bool:
        return self._draw_chains

    @draw_chains.setter
    def draw_chains(self, value: bool) -> None:
        """The 3D view asks for the VKCs' joint frames in the snapshots (a command)."""
        self._draw_chains = bool(value)
        if self.alive:
            self.submit("viewer: chains", _DrawChains(self._draw_chains))

    def idle_wait(self, needed_s: float) -> float:
        """0: the web process's work no longer competes with the control loop's."""
        return 0.0

    def wait_for_idle(self, needed_s: float, *, limit_s: float = 0.01) -> None:
        """Returns at once (see :meth:`idle_wait`)."""

    # ------------------------------------------------------------------------ lifecycle
    def start_thread(self) -> None:
        """Start the child, wait until it has built the project and runs its control
        thread, then read its messages in a thread (idempotent).

        Raises:
            CommandError: the child could not build the project or did not start.
        """
        if self._process is not None:
            return
        config = LoopConfig(self.project_dir, self.spec, self.skill_renames, self.realtime,
                            self.pin_cpu, self.lift_web_threads, self.scene_version,
                            self._draw_chains, skills_on=self.skills is not None,
                            sys_path=tuple(sys.path), cpus=start_cpus())
        process, here = launch(config)
        self._conn, self._process = here, process
        self._await_ready(here, process)
        self._reader = threading.Thread(target=self._read_loop, name="itasc-loop-reader",
                                        daemon=True)
        self._reader.start()
        if self.realtime_active and self.control_cpu is not None:
            self._kept_off = set_process_cpus(other_cpus(self.control_cpu)) > 0

    def _await_ready(self, conn: Connection, process: subprocess.Popen[bytes]) -> None:
        deadline = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < deadline:
            if not conn.poll(0.1):
                if process.poll() is not None:
                    break
                continue
            try:
                message = pickle.loads(conn.recv_bytes())
            except (EOFError, OSError):
                break
            if message[0] == "ready":
                info = message[1]
                self.pid, self.realtime_active = info["pid"], info["realtime_active"]
                self.control_cpu = info["control_cpu"]
                return
            if message[0] == "failed":
                self._stop_process()
                raise CommandError(f"the control loop could not start: {message[1]}",
                                   code="invalid_project")
            self._dispatch(message)
        self._stop_process()
        raise CommandError("the control loop process did not start", code="unavailable")

    def shutdown(self, timeout: float = 5.0) -> None:
        """Stop the child (its robots hold still); pending commands are refused."""
        self._closing = True
        if self._conn is not None:
            try:
                with self._send_lock:
                    self._conn.send_bytes(pickle.dumps(("shutdown",)))
            except (OSError, ValueError):
                pass
        self._stop_process(timeout)
        if self._kept_off:  # the web process may use every CPU again
            set_process_cpus(set(start_cpus()))
            self._kept_off = False
        if self._reader is not None:
            self._reader.join(timeout)
            self._reader = None
        self._fail_pending("the session is shutting down")

    def _stop_process(self, timeout: float = 5.0) -> None:
        process = self._process
        if process is not None:
            for stop in (None, process.terminate, process.kill):
                if stop is not None:
                    stop()
                try:
                    process.wait(timeout)
                    break
                except subprocess.TimeoutExpired:
                    continue
        if self._conn is not None:
            self._conn.close()
        self._dead = True

    # ------------------------------------------------------------------------- commands
    @property
    def commands(self) -> LoopProcess:
        """``commands.submit(name, action)`` as on a runner."""
        return self

    def submit(
        self, name: str, action: Callable[..., Any], prepare: Prepare | None = None
    ) -> Future[Any]:
        """Send ``action(runner)`` (with ``prepare``: ``prepare(runner)`` run in the
        child outside its control thread, then ``action(runner, prepared)``) to the child;
        returns the future of its result. What cannot be sent fails the future at once."""
        future: Future[Any] = Future()
        try:
            payload = cloudpickle.dumps((action, prepare), protocol=pickle.HIGHEST_PROTOCOL)
        except Exception as error:
            future.set_exception(CommandError(
                f"the command {name!r} cannot be sent to the control loop: "
                f"{type(error).__name__}: {error}"))
            return future
        if not self.alive or self._conn is None:
            future.set_exception(CommandError("the control loop is not running",
                                              code="unavailable"))
            return future
        command_id = next(self._ids)
        with self._lock:
            self._futures[command_id] = (name, future)
        try:
            with self._send_lock:
                self._conn.send_bytes(pickle.dumps(("command", command_id, name, payload),
                                                   protocol=pickle.HIGHEST_PROTOCOL))
        except (OSError, ValueError):
            self._died()
        return future

    # ------------------------------------------------------------------------- reading
    def _read_loop(self) -> None:
        conn = self._conn
        assert conn is not None
        while True:
            try:
                message = pickle.loads(conn.recv_bytes())
            except (EOFError, OSError, ValueError):
                break
            try:
                self._dispatch(message)
            except Exception:  # a listener's fault must not stop the reading
                logger.exception("loop message %r failed", message[0])
        self._died()

    def _dispatch(self, message: tuple[Any, ...]) -> None:
        kind = message[0]
        if kind == "frame":
            self._take_frame(decode_frame(message))
        elif kind == "link":
            self.link_figures = message[1]
        elif kind == "result":
            _, command_id, seconds, payload = message
            try:
                ok, value, spec = pickle.loads(payload)
            except Exception as error:  # e.g. a class whose __init__ pickle cannot call
                ok, value, spec = False, CommandError(
                    f"the command's result cannot be read from the control loop "
                    f"({type(error).__name__}: {error})"), None
            if spec is not None:
                self.spec = spec
            with self._lock:
                name, future = self._futures.pop(command_id, ("?", None))
            self.command_times_s.append((name, seconds))
            if future is not None and future.set_running_or_notify_cancel():
                if ok:
                    future.set_result(value)
                else:
                    future.set_exception(value)

    def _take_frame(self, frame: LiveFrame) -> None:
        known = self._events[-1].seq if self._events else 0
        fresh = [e for e in frame.events if e.seq > known]
        if fresh:
            self._events.extend(fresh)
            self.event_log = tuple(self._events)
        self.latest = frame
        for listener in self.publish_listeners:
            listener(frame)
        self.published.set()

    def _died(self) -> None:
        """The pipe closed: a shutdown, or the child died (then: state ``error``)."""
        if self._dead and self._closing:
            return
        self._dead = True
        if not self._closing and self.latest is not None:
            code = self._process.poll() if self._process is not None else None
            snapshot = self.latest.snapshot
            self.latest = dataclasses.replace(
                self.latest, seq=self.latest.seq + 1, wall_time=time.time(),
                state=RunState.ERROR, error=ErrorInfo(
                    message=f"the control loop process ended (exit code {code}); "
                    "reset the session", tick=snapshot.steps, time=snapshot.time,
                    kind="LoopProcessEnded"))
            self.published.set()
        self._fail_pending("the control loop process ended")

    def _fail_pending(self, message: str) -> None:
        with self._lock:
            pending, self._futures = self._futures, {}
        for _name, future in pending.values():
            if future.set_running_or_notify_cancel():
                future.set_exception(CommandError(message, code="unavailable"))


@dataclasses.dataclass(frozen=True)
class _DrawChains:
    """A picklable runner action: set ``draw_chains``."""

    value: bool

    def __call__(self, runner: Any) -> None:
        set_draw_chains(runner, self.value)


def _twin_frame(app: Application, spec: ProjectSpec, scene_version: int) -> LiveFrame:
    """The frame shown before the child's first one: the twin at time 0 (both are built
    from the same spec, so it is the child's initial state)."""
    return LiveFrame(
        seq=0, wall_time=time.time(), state=RunState.IDLE, error=None, rate_hz=app.rate_hz,
        stats=TickStatistics(), snapshot=SnapshotTaker(app).take(links=True),
        events=(), fsm_states=(), scene_version=scene_version,
    )


def make_loop(
    mode: LoopMode, project_dir: Path, spec: ProjectSpec, app: Application,
    skills: SkillsHook | None, realtime: bool, scene_version: int = 0,
) -> Runner | LoopProcess:
    """The control loop of ``mode`` running ``app`` (in process mode: its twin)."""
    if mode == "process":
        return LoopProcess(project_dir, spec, app, skills=skills, realtime=realtime,
                           scene_version=scene_version)
    runner = Runner(app, spec, realtime=realtime, skills=skills)
    if scene_version:
        runner.scene_version = scene_version
        runner.publish()
    return runner
