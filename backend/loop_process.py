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
  ``("failed", message)`` when the project cannot be built, ``("frame", envelope, pieces,
  robots)`` for a published frame (encoded a piece at a time by the control thread itself
  in its idle time: :mod:`backend.frame_wire`; when no idle time comes, the oldest
  waiting frames are dropped, so frames stay fresh), ``("link", figures)`` every
  ``LINK_REPORT_EVERY``
  frames, ``("result", id, ok, value, spec, seconds)`` per command (``spec``:
  the runner's project when the command changed it, else None; ``seconds``: the
  command's time in the control thread). A result or exception that cannot cross becomes
  a :class:`CommandError` with its message.

Frames wait in a ring (never results are dropped) until the control thread has time to
encode them; the child's sender thread alone writes to the pipe, so the control thread
never blocks on the web side (:class:`backend.loop_link.ChildLink`).
"""

from __future__ import annotations

import os
import pickle
import socket
import subprocess
import sys
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from pathlib import Path

from backend.frame_wire import PROTOCOL
from backend.loop_link import ChildLink
from backend.realtime import (
    adopt_cpus,
    control_cpu,
    favour_control_thread,
    other_cpus,
    set_process_cpus,
)
from backend.runner import Runner
from backend.session_skills import build_studio_parts
from studio.project.schema import ProjectSpec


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
    runner.idle_work.append(link)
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

