"""Late ticks that structural edits cost a running session (laser_tracing, over REST).

Run with ``.venv/bin/python benchmarks/bench_live_edits.py [--repeats N] [--realtime]
[--loop thread]`` (``--realtime``: the session's real-time scheduling, as ``serve
--realtime``; ``--loop``: the control loop in its own process, as ``serve`` runs it, by
default, or in a thread of the server). Each repeat opens
a copy of laser_tracing, serves it on a free port, starts the run in real time (no 3D view)
and lets it settle; then it counts the late ticks of a quiet window and of a window of the
same length holding three edits over REST (add an object frame, a VKC on it, a CC on that
VKC), and prints both, the edits' answer times, the ticks between an edit's answer and the
first frame that showed it, how long each edit held the control thread, and whether the
simulated time and the skills' active states went on unchanged. The difference of the two
late counts is what the edits cost; on a loaded machine both include ticks that waited for
a CPU.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx

from backend.app import create_app
from backend.loop_client import LoopProcess
from backend.runner import favour_control_thread
from backend.server import ServerThread
from backend.session import Session
from studio.application import Application
from studio.project.live import SpecEdit

#: how long each edit held the runner thread [ms] (thread mode: SpecEdit.apply, timed;
#: process mode: the edit command's time in the child's control thread)
APPLY_MS: list[float] = []


def _timed_apply(self: SpecEdit, app: Application) -> None:
    started = time.perf_counter()
    try:
        _APPLY(self, app)
    finally:
        APPLY_MS.append(1e3 * (time.perf_counter() - started))


_APPLY = SpecEdit.apply

LASER_TRACING = Path(__file__).resolve().parents[1] / "projects" / "laser_tracing"
EDITS: list[tuple[str, dict[str, Any]]] = [
    ("/api/scene/object-frames", {"name": "table_side", "body": "Table", "segment": "top"}),
    ("/api/vkcs", {"name": "VKC_Side", "o1": "laser_left", "o2": "table_side"}),
    ("/api/tasks", {"name": "CC_Side", "vkc": "VKC_Side", "priority": 3, "outputs": ["z"],
                    "weights": 0.01}),
]


def _late(http: httpx.Client) -> int:
    late: int = http.get("/api/run").json()["stats"]["late_ticks"]
    return late


def one_run(window_s: float, settle_s: float, realtime: bool = False,
            loop: str = "process") -> dict[str, Any]:
    """One session: late ticks of a quiet window, then of a window with the three edits."""
    with tempfile.TemporaryDirectory() as folder:
        project = Path(folder) / "laser_tracing"
        shutil.copytree(LASER_TRACING, project, ignore=shutil.ignore_patterns("*.bak"))
        session = Session.open(project, realtime=realtime,
                               loop="thread" if loop == "thread" else "process")
        server = ServerThread(create_app(session))
        server.start()
        try:
            with httpx.Client(base_url=server.url, timeout=30.0) as http:
                http.post("/api/run/start").raise_for_status()
                time.sleep(settle_s)
                start = _late(http)
                time.sleep(window_s)
                quiet = _late(http) - start
                start = _late(http)
                began = time.monotonic()
                answers_ms: list[float] = []
                ticks_to_effect: list[int] = []
                states, t_before = session.frame.fsm_states, session.frame.snapshot.time
                for url, body in EDITS:
                    sent = time.perf_counter()
                    http.post(url, json=body).raise_for_status()
                    answers_ms.append(1e3 * (time.perf_counter() - sent))
                    at_answer = session.frame.snapshot.steps
                    ticks_to_effect.append(_ticks_until_in_effect(session, body["name"],
                                                                  at_answer))
                unchanged = (session.frame.fsm_states == states
                             and session.frame.snapshot.time > t_before)
                time.sleep(max(0.0, window_s - (time.monotonic() - began)))
                edited = _late(http) - start
                http.post("/api/run/stop")
                if isinstance(session.runner, LoopProcess):
                    APPLY_MS.extend(1e3 * s for name, s in session.runner.command_times_s
                                    if name == "edit")
        finally:
            server.stop()
            session.close()
    return {"quiet_late": quiet, "edit_late": edited, "answers_ms": answers_ms,
            "ticks_to_effect": ticks_to_effect, "unchanged": unchanged}


def _ticks_until_in_effect(session: Session, name: str, at_answer: int) -> int:
    """Ticks from an edit's answer (the steps of the latest frame then) until the first
    published frame that shows the element (the runner publishes right after a command,
    so 0 when the answer's frame already had it)."""
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        snapshot = session.frame.snapshot
        if (name in snapshot.frame_poses or name in snapshot.features
                or any(t.name == name for t in snapshot.tasks)):
            return max(0, snapshot.steps - at_answer)
        time.sleep(0.0005)
    return -1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="sessions (default 3)")
    parser.add_argument("--window", type=float, default=2.0, help="window length [s]")
    parser.add_argument("--settle", type=float, default=2.0, help="settling time [s]")
    parser.add_argument("--realtime", action="store_true",
                        help="real-time scheduling of the session (SCHED_FIFO, pinning)")
    parser.add_argument("--loop", choices=["process", "thread"], default="process",
                        help="the control loop in its own process (default) or a thread")
    args = parser.parse_args()
    favour_control_thread()
    if args.loop == "thread":  # (process mode: the child times its commands itself)
        SpecEdit.apply = _timed_apply  # type: ignore[method-assign]
    runs = [one_run(args.window, args.settle, args.realtime, args.loop)
            for _ in range(max(1, args.repeats))]
    print(f"control loop: {'its own process' if args.loop == 'process' else 'a thread'}")
    print(f"{'run':>3}  {'quiet late':>10}  {'edits late':>10}  {'answers [ms]':>22}  "
          "ticks to effect  time and skills went on")
    for index, run in enumerate(runs, 1):
        answers = " ".join(f"{a:6.1f}" for a in run["answers_ms"])
        print(f"{index:>3}  {run['quiet_late']:>10}  {run['edit_late']:>10}  {answers:>22}  "
              f"{run['ticks_to_effect']}  {run['unchanged']}")
    extra = [run["edit_late"] - run["quiet_late"] for run in runs]
    print(f"late ticks the three edits cost (edits − quiet window): median "
          f"{statistics.median(extra)}, max {max(extra)}")
    print(f"runner time of an edit command [ms]: median "
          f"{statistics.median(APPLY_MS):.3f}, max {max(APPLY_MS):.3f} ({len(APPLY_MS)} edits)")


if __name__ == "__main__":
    main()
