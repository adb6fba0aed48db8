"""Sweeps of the studio: one sweep at a time on Ray, beside the live session.

A sweep runs in a thread of its own that drives Ray (:mod:`studio.sweep`); the runs are
Ray worker processes, so the session's control thread keeps its deadlines (by default a
sweep of the studio uses one worker fewer than the machine's cores, leaving one to the
session: :func:`default_workers`). Ray starts with
the first sweep (seconds) and stays up for the next ones; it is shut down when the server
exits. Each sweep writes its files (results.csv, summary.json, objective.png) into a
temporary folder whose path the status gives; its rows are also kept in memory for
``GET /api/sweeps/{id}``.
"""

from __future__ import annotations

import atexit
import itertools
import os
import tempfile
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from studio.sweep.engine import RayEngine
from studio.sweep.results import ResultRow
from studio.sweep.runner import SweepProgress, SweepSetup, run_sweep

__all__ = ["SweepJob", "SweepService"]

State = Literal["starting", "running", "done", "cancelled", "failed"]


@dataclass
class SweepJob:
    """One sweep of the studio and what it has produced so far."""

    id: int
    setup: SweepSetup
    workers: int | None
    out: Path
    state: State = "starting"
    rows: list[ResultRow] = field(default_factory=list)
    summary: dict[str, Any] | None = None
    error: str = ""
    stop: threading.Event = field(default_factory=threading.Event)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def status(self) -> dict[str, Any]:
        """The JSON of ``GET /api/sweeps/{id}``."""
        with self.lock:
            rows = [row.to_dict() for row in self.rows]
            good = [row for row in self.rows if row.ok]
            best = min(good, key=lambda row: row.objective) if good else None
            return {
                "id": self.id,
                "state": self.state,
                "planned": len(self.setup.plan.runs),
                "done": len(rows),
                "failed": sum(not row.ok for row in self.rows),
                "parameters": [
                    {"name": p.name, "full": p.leaf.name, "path": list(p.leaf.path),
                     "values": p.values.text}
                    for p in self.setup.plan.parameters
                ],
                "objective": self.setup.objective,
                "rows": rows,
                "best": best.to_dict() if best else None,
                "summary": self.summary,
                "error": self.error,
                "out": str(self.out),
            }


def default_workers() -> int:
    """Runs at a time when the studio does not say: one core is left to the live session."""
    return max(1, (os.cpu_count() or 1) - 1)


class SweepService:
    """Runs the studio's sweeps, one at a time, on one Ray kept for the server's life."""

    def __init__(self, address: str | None = None) -> None:
        self._address = address
        self._engine: RayEngine | None = None
        self._jobs: dict[int, SweepJob] = {}
        self._ids = itertools.count(1)
        self._lock = threading.Lock()
        atexit.register(self.close)

    def start(self, setup: SweepSetup, workers: int | None) -> SweepJob:
        """Start a sweep in its own thread.

        Raises:
            RuntimeError: a sweep is still running.
        """
        with self._lock:
            busy = [job for job in self._jobs.values() if job.state in ("starting", "running")]
            if busy:
                raise RuntimeError(f"sweep {busy[0].id} is still running: cancel it first")
            out = Path(tempfile.mkdtemp(prefix="itasc-studio-sweep-"))
            job = SweepJob(next(self._ids), setup, workers, out)
            self._jobs[job.id] = job
        threading.Thread(target=self._run, args=(job,), name=f"sweep-{job.id}",
                         daemon=True).start()
        return job

    def job(self, job_id: int) -> SweepJob | None:
        """A sweep by id."""
        return self._jobs.get(job_id)

    def _engine_for(self, workers: int | None) -> RayEngine:
        if self._engine is not None and workers not in (None, self._engine.workers):
            self._engine.close()  # another number of workers: a new local Ray
            self._engine = None
        if self._engine is None:
            self._engine = RayEngine(self._address, workers or default_workers())
        return self._engine

    def _run(self, job: SweepJob) -> None:
        def on_row(_progress: SweepProgress, row: ResultRow) -> None:
            with job.lock:
                job.rows.append(row)

        try:
            engine = self._engine_for(job.workers)
            with job.lock:
                job.state = "running"
            summary = run_sweep(job.setup, engine, job.out, on_row=on_row,
                                should_stop=job.stop.is_set)
            with job.lock:
                job.summary = summary
                job.state = "cancelled" if summary["interrupted"] else "done"
        except Exception as error:  # reported in the status; the server goes on
            with job.lock:
                job.state = "failed"
                job.error = f"{type(error).__name__}: {error}"

    def close(self) -> None:
        """Stop running sweeps and shut Ray down."""
        for job in list(self._jobs.values()):
            job.stop.set()
        if self._engine is not None:
            self._engine.close()
            self._engine = None
