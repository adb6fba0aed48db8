"""Late ticks that structural edits cost a running session (laser_tracing, over REST).

Run with ``.venv/bin/python benchmarks/bench_live_edits.py [--repeats N] [--realtime]``
(``--realtime``: the session's real-time scheduling, as ``serve --realtime``). Each repeat opens
a copy of laser_tracing, serves it on a free port, starts the run in real time (no 3D view)
and lets it settle; then it counts the late ticks of a quiet window and of a window of the
same length holding three edits over REST (add an object frame, a VKC on it, a CC on that
VKC), and prints both, the edits' answer times, the ticks between an edit's answer and the
first tick that ran with it, and how long each edit held the runner thread. The difference
of the two late counts is what the edits cost; on a loaded machine both include ticks that
waited for a CPU.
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
from backend.runner import favour_control_thread
from backend.server import ServerThread
from backend.session import Session
from studio.application import Application
from studio.project.live import SpecEdit

#: how long each edit held the runner thread [ms] (SpecEdit.apply, timed)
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


def one_run(window_s: float, settle_s: float, realtime: bool = False) -> dict[str, Any]:
    """One session: late ticks of a quiet window, then of a window with the three edits."""
    with tempfile.TemporaryDirectory() as folder:
        project = Path(folder) / "laser_tracing"
        shutil.copytree(LASER_TRACING, project, ignore=shutil.ignore_patterns("*.bak"))
        session = Session.open(project, realtime=realtime)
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
                for url, body in EDITS:
                    sent = time.perf_counter()
                    http.post(url, json=body).raise_for_status()
                    answers_ms.append(1e3 * (time.perf_counter() - sent))
                    at_answer = session.runner.app.steps
                    ticks_to_effect.append(_ticks_until_in_effect(session, body["name"],
                                                                  at_answer))
                time.sleep(max(0.0, window_s - (time.monotonic() - began)))
                edited = _late(http) - start
                http.post("/api/run/stop")
        finally:
            server.stop()
            session.close()
    return {"quiet_late": quiet, "edit_late": edited, "answers_ms": answers_ms,
            "ticks_to_effect": ticks_to_effect}


def _ticks_until_in_effect(session: Session, name: str, at_answer: int) -> int:
    """Ticks from an edit's answer until one that ran with the element (0: it was in the
    application when the answer came, so the next tick uses it)."""
    app = session.runner.app
    present = (name in app.scene.object_frames or name in app.vkcs or name in app.ccs)
    return 0 if present else max(0, app.steps - at_answer)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="sessions (default 3)")
    parser.add_argument("--window", type=float, default=2.0, help="window length [s]")
    parser.add_argument("--settle", type=float, default=2.0, help="settling time [s]")
    parser.add_argument("--realtime", action="store_true",
                        help="real-time scheduling of the session (SCHED_FIFO, pinning)")
    args = parser.parse_args()
    favour_control_thread()
    SpecEdit.apply = _timed_apply  # type: ignore[method-assign]
    runs = [one_run(args.window, args.settle, args.realtime)
            for _ in range(max(1, args.repeats))]
    print(f"{'run':>3}  {'quiet late':>10}  {'edits late':>10}  {'answers [ms]':>22}  "
          "ticks to effect")
    for index, run in enumerate(runs, 1):
        answers = " ".join(f"{a:6.1f}" for a in run["answers_ms"])
        print(f"{index:>3}  {run['quiet_late']:>10}  {run['edit_late']:>10}  {answers:>22}  "
              f"{run['ticks_to_effect']}")
    extra = [run["edit_late"] - run["quiet_late"] for run in runs]
    print(f"late ticks the three edits cost (edits − quiet window): median "
          f"{statistics.median(extra)}, max {max(extra)}")
    print(f"runner time of an edit (SpecEdit.apply) [ms]: median "
          f"{statistics.median(APPLY_MS):.3f}, max {max(APPLY_MS):.3f} ({len(APPLY_MS)} edits)")


if __name__ == "__main__":
    main()
