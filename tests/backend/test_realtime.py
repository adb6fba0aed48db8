"""Real-time scheduling of a session (``--realtime``): the runner thread ``SCHED_FIFO``
pinned to one CPU, the process's other Python threads ``SCHED_FIFO`` below it (threads
started later alike), native worker threads of libraries left alone.

Each case runs in a child process (so that pytest's own threads are never made real-time)
and is skipped where the OS refuses ``SCHED_FIFO`` (no root or ``CAP_SYS_NICE``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from backend.realtime import make_thread_realtime

ROOT = Path(__file__).resolve().parents[2]

CHILD = textwrap.dedent(
    """
    import json, os, sys, threading, time
    from pathlib import Path
    from backend.realtime import CONTROL_PRIORITY, WEB_PRIORITY
    from backend.session import Session

    def policy(tid):
        return [os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority,
                sorted(os.sched_getaffinity(tid))]

    before = threading.Event(); done = threading.Event(); ids = {}
    def web():  # a thread that exists before the runner starts
        ids["web"] = threading.get_native_id(); before.set(); done.wait(30)
    threading.Thread(target=web, daemon=True).start(); before.wait(10)
    session = Session.open(Path(sys.argv[1]), realtime=True)
    session.start()
    for _ in range(500):  # the runner takes its scheduling when its thread starts
        if session.runner.realtime_active and session.runner.control_cpu is not None:
            break
        time.sleep(0.01)
    runner_tid = session.runner.native_thread_id
    python_ids = {t.native_id for t in threading.enumerate()}
    native = [int(t) for t in os.listdir("/proc/self/task") if int(t) not in python_ids]
    def later():  # started after the runner, by the (lifted) main thread
        ids["later"] = threading.get_native_id(); ids["later_policy"] = policy(0)
    thread = threading.Thread(target=later); thread.start(); thread.join()
    print(json.dumps({
        "active": session.runner.realtime_active, "cpu": session.runner.control_cpu,
        "runner": policy(runner_tid), "web": policy(ids["web"]), "main": policy(0),
        "later": ids["later_policy"], "fifo": os.SCHED_FIFO,
        "native_fifo": [t for t in native if os.sched_getscheduler(t) == os.SCHED_FIFO],
        "control_priority": CONTROL_PRIORITY, "web_priority": WEB_PRIORITY,
        "cpus": sorted(os.sched_getaffinity(runner_tid) | os.sched_getaffinity(0)),
    }))
    done.set(); session.close()
    """
)


def _may_use_fifo() -> bool:
    """Whether this process may make a thread SCHED_FIFO (tried in a child process)."""
    probe = ("import sys; from backend.realtime import make_thread_realtime;"
             "sys.exit(0 if make_thread_realtime(1) else 1)")
    return subprocess.run([sys.executable, "-c", probe], cwd=ROOT).returncode == 0


def test_refused_realtime_answers_false_without_raising() -> None:
    """An impossible priority is refused by the OS: the helper says so and the calling
    thread's policy stays what it was."""
    was = os.sched_getscheduler(0)
    assert make_thread_realtime(10_000) is False
    assert os.sched_getscheduler(0) == was


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux scheduling")
def test_realtime_session_lifts_the_web_threads_below_the_runner(project_dir: Path) -> None:
    if not _may_use_fifo():
        pytest.skip("the OS refuses SCHED_FIFO here (no CAP_SYS_NICE)")
    done = subprocess.run([sys.executable, "-c", CHILD, str(project_dir)], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-3000:]
    seen = json.loads(done.stdout.strip().splitlines()[-1])
    fifo = seen["fifo"]
    assert seen["active"] is True
    assert seen["runner"][:2] == [fifo, seen["control_priority"]]
    for thread in ("web", "main", "later"):  # before, the caller, and started afterwards
        assert seen[thread][:2] == [fifo, seen["web_priority"]], thread
    assert seen["web_priority"] < seen["control_priority"]
    assert seen["native_fifo"] == [], "a native worker thread was made real-time"
    if len(seen["cpus"]) > 1:  # pinned: the runner on the last CPU; the others free
        assert seen["cpu"] == seen["cpus"][-1]
        assert seen["runner"][2] == [seen["cpu"]]
        for thread in ("web", "main", "later"):
            assert seen[thread][2] == seen["cpus"], thread
    else:
        assert seen["cpu"] is None
