"""Operating-system scheduling for the control loop: real-time priority, CPU affinity,
timer slack, the interpreter's GIL switch interval and the garbage collector.

Why the web side's threads matter to the loop (measured, docs/backend.md "Real time"):
the control thread shares the interpreter lock (GIL) with uvicorn, viser and the 3D
view's mirror. With ``SCHED_FIFO`` the control thread itself is never preempted by other
processes, but a web thread that holds the GIL can be: on a loaded machine the control
thread then waits for the lock for as long as the other process runs (ticks of 15 ms wall
time for 0.7 ms of CPU). :func:`lift_python_threads` gives every Python thread of the
process a real-time priority below the control thread's, so that a thread holding the GIL
runs on to its next switch point (at most :data:`SWITCH_INTERVAL_S`) instead of sleeping
with it, and :func:`pin_control_thread` keeps the control thread on one CPU (the last the
process may use, when it may use more than one), where its caches stay its own.
"""

from __future__ import annotations

import ctypes
import gc
import os
import sys
import threading

#: GIL switch interval [s] while a session runs: a thread that holds the GIL (the 3D view,
#: the web server) hands it over after at most this long, so the control thread, woken at
#: its deadline, waits ≤ 0.5 ms for it instead of up to Python's default 5 ms.
SWITCH_INTERVAL_S = 0.0005
#: Timer slack [ns] of the control thread: Linux may delay a sleeping thread's wake-up by
#: its timer slack (50 µs by default) to batch timers.
TIMER_SLACK_NS = 1000
#: ``prctl`` option that sets the calling thread's timer slack (linux/prctl.h).
_PR_SET_TIMERSLACK = 29
#: ``SCHED_FIFO`` priority of the control thread.
CONTROL_PRIORITY = 10
#: ``SCHED_FIFO`` priority of the process's other threads (:func:`lift_process_threads`):
#: above every normal process, below the control thread.
WEB_PRIORITY = 1
#: The CPUs the process may use, as it started (before any thread was pinned: a thread
#: inherits its creator's affinity, so a later runner started by a web thread asks this).
_START_CPUS: frozenset[int] = frozenset(
    getattr(os, "sched_getaffinity", lambda _pid: set())(0))


def favour_control_thread() -> None:
    """Shorten the interpreter's GIL switch interval (process-wide) for real-time ticking."""
    if sys.getswitchinterval() > SWITCH_INTERVAL_S:
        sys.setswitchinterval(SWITCH_INTERVAL_S)


def freeze_long_lived_objects() -> None:
    """Move every object alive now out of the garbage collector's generations
    (``gc.freeze``).

    Called when a run starts: the models, meshes, modules and the application built until
    then are never garbage, yet a full (generation 2) collection would traverse them all,
    holding the GIL for tens of milliseconds (75 ms measured for laser_tracing with the 3D
    view). Frozen, they are skipped; what is allocated later is collected as usual. A frozen
    object is still freed when its reference count drops to zero; only reference cycles that
    were alive at a start and die later stay until the process ends.
    """
    gc.freeze()


def tighten_timer_slack(nanoseconds: int = TIMER_SLACK_NS) -> bool:
    """Set the calling thread's timer slack (Linux ``prctl(PR_SET_TIMERSLACK)``): its
    sleeps then end within ``nanoseconds`` of their time. Returns whether it worked."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return int(libc.prctl(_PR_SET_TIMERSLACK, ctypes.c_ulong(nanoseconds), 0, 0, 0)) == 0
    except (OSError, AttributeError):
        return False


def make_thread_realtime(priority: int = CONTROL_PRIORITY, thread_id: int = 0) -> bool:
    """Ask the OS to schedule a thread first-in-first-out (Linux ``SCHED_FIFO``).

    ``thread_id`` is the kernel's id of the thread (``threading.get_native_id()``; 0: the
    calling thread). Needs the privilege to do so (root or ``CAP_SYS_NICE``); returns
    whether it worked. The runner sleeps between ticks, so it cannot starve the machine.
    """
    setter = getattr(os, "sched_setscheduler", None)
    if setter is None:
        return False
    try:
        setter(thread_id, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError):
        return False
    return True


def python_thread_ids() -> list[int]:
    """The kernel ids of the process's Python threads now (the threads that can hold the
    GIL; native worker threads of libraries such as OpenBLAS are not among them)."""
    return [thread.native_id for thread in threading.enumerate()
            if thread.native_id is not None]


def control_cpu() -> int | None:
    """The CPU the control thread is pinned to (the last the process may use), or None
    when the process may use only one (or affinity is not supported)."""
    cpus = sorted(_START_CPUS)
    return cpus[-1] if len(cpus) > 1 else None


def _set_affinity(thread_id: int, cpus: set[int]) -> bool:
    setter = getattr(os, "sched_setaffinity", None)
    if setter is None:
        return False
    try:
        setter(thread_id, cpus)
    except OSError:
        return False
    return True


def pin_control_thread(cpu: int | None) -> bool:
    """Pin the calling (control) thread to ``cpu`` (None: leave it free). Returns whether
    it is pinned."""
    return cpu is not None and _set_affinity(0, {cpu})


def lift_python_threads(priority: int = WEB_PRIORITY, *, skip: int | None = None) -> int:
    """Give every Python thread of the process (but ``skip``, a kernel thread id)
    ``SCHED_FIFO`` at ``priority``; returns how many were lifted (0: not permitted).

    Threads started later inherit it from the thread that starts them. A Python thread that
    holds the GIL is then not preempted by other processes while the control thread waits
    for the lock. Native worker threads of libraries are left alone: they never hold the
    GIL, and some of them spin while they wait for work (as ``SCHED_FIFO`` threads they
    would keep every normal process off their CPU). Their CPU affinity is not changed:
    pinned to fewer CPUs, the web threads would wait for each other.
    """
    lifted = 0
    for thread_id in python_thread_ids():
        if thread_id != skip and make_thread_realtime(priority, thread_id):
            lifted += 1
    return lifted


def take_control_thread_realtime(*, pin_cpu: bool = True, lift_others: bool = True
                                 ) -> tuple[bool, int | None]:
    """In the control thread: ``SCHED_FIFO`` for it (:func:`make_thread_realtime`),
    pinned to a CPU of its own with ``pin_cpu`` (:func:`control_cpu`), and with
    ``lift_others`` a lower ``SCHED_FIFO`` priority for the process's other Python threads
    (:func:`lift_python_threads`), so that a thread holding the GIL is not preempted by
    other processes while the control thread waits for the lock. Returns whether the OS
    granted it and the CPU the thread is pinned to (None: none)."""
    if not make_thread_realtime():
        return False, None
    cpu = control_cpu() if pin_cpu else None
    pinned = cpu if pin_control_thread(cpu) else None
    if lift_others:
        lift_python_threads(skip=threading.get_native_id())
    return True, pinned


def other_cpus(cpu: int) -> set[int]:
    """The CPUs the process started with, but ``cpu`` (all of them if that leaves none)."""
    others = set(_START_CPUS) - {cpu}
    return others or set(_START_CPUS)


def start_cpus() -> frozenset[int]:
    """The CPUs the process could use when this module was imported."""
    return _START_CPUS


def adopt_cpus(cpus: frozenset[int]) -> None:
    """A loop process started by a web process that already keeps off the control CPU:
    take ``cpus`` (the web process's own start set) as this process's start set, and allow
    every thread on them (where permitted)."""
    global _START_CPUS
    if cpus and set_process_cpus(set(cpus)):
        _START_CPUS = frozenset(cpus)


def set_process_cpus(cpus: set[int]) -> int:
    """Restrict every thread of the process to ``cpus`` (threads started later inherit it
    from their creator); returns how many threads were changed (0: not permitted)."""
    try:
        thread_ids = [int(name) for name in os.listdir("/proc/self/task")]
    except OSError:
        thread_ids = [0]
    return sum(_set_affinity(thread_id, cpus) for thread_id in thread_ids)
