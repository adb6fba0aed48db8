"""Ray as the sweep's engine: a local Ray started on demand, or a cluster by address.

:class:`RayEngine` starts (or joins) Ray once; :meth:`RayEngine.map` submits one Ray task
per run (``num_cpus=1``), keeps at most ``workers`` of them in flight (twice that
queued on a local Ray of its own, whose CPU count caps the runs at once), and yields each
outcome as it finishes (:func:`ray.wait`), so rows stream back in completion order.
Leaving the loop early (Ctrl-C, a stop request) cancels the queued tasks.

A local Ray gets ``num_cpus = workers`` (so ``--workers`` runs at once), no dashboard, a
small object store and its session folder (logs, sockets) in a fresh temporary folder,
removed when the engine closes. Ray's start-up takes seconds; it happens once, before the
sweep's clock starts.
"""

from __future__ import annotations

import logging
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Generator, Sequence
from typing import Any

from studio.sweep.worker import ProjectFiles, RunOutcome, execute_run, warm_up

__all__ = ["RayEngine", "RunTask"]

#: Starts of a local Ray tried before giving up (a raylet waits a fixed 15 s for its agents).
START_ATTEMPTS = 3
#: Object store of a local Ray [bytes]: a run's inputs and outcome are a few kB.
OBJECT_STORE_BYTES = 96 * 1024 * 1024

# One run to submit: (index, spec as a dict)
RunTask = tuple[int, dict[str, Any]]


class RayEngine:
    """A Ray connection for sweeps (a context manager; :meth:`close` ends what it started)."""

    def __init__(self, address: str | None = None, workers: int | None = None) -> None:
        try:
            import ray
        except ModuleNotFoundError as error:
            raise RuntimeError(
                "sweeps run on Ray, which is not installed: uv sync --extra sweep"
            ) from error
        if workers is not None and workers < 1:
            raise ValueError(f"--workers must be ≥ 1, got {workers}")
        self._ray = ray
        self._temp_dir: str | None = None
        self._owned = False
        started = time.perf_counter()
        if not ray.is_initialized():
            os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
            if address is None:
                self._temp_dir = tempfile.mkdtemp(prefix="itasc-ray-")
                self._init_local(workers or os.cpu_count() or 1)
            else:
                ray.init(address=address, log_to_driver=False, logging_level=logging.WARNING)
            self._owned = True
        self.start_s = time.perf_counter() - started
        resources = ray.cluster_resources()
        self.num_cpus = int(resources.get("CPU", 1))
        self.address = address or "local"
        self.workers = workers or self.num_cpus
        self._remote: Any = ray.remote(num_cpus=1)(execute_run)
        self._warm_up: Any = ray.remote(num_cpus=1)(warm_up)
        self._warm: set[str] = set()

    def warm_up(self, project: ProjectFiles, spec: dict[str, Any]) -> float:
        """Start ``workers`` worker processes and prepare them for ``project`` (once per
        project); returns the seconds it took (kept out of the sweep's own time)."""
        if project.digest in self._warm:
            return 0.0
        started = time.perf_counter()
        ref = self._ray.put(project)
        self._ray.get([self._warm_up.remote(ref, spec, 1.0) for _ in range(self.workers)])
        self._warm.add(project.digest)
        return time.perf_counter() - started

    def _init_local(self, num_cpus: int) -> None:
        # Ray's agents are Python processes; where bytecode is not written
        # (PYTHONDONTWRITEBYTECODE) each start re-compiles ray and can exceed the raylet's
        # fixed wait for its agents on a loaded machine: let Ray's processes write it.
        # On a machine so loaded that an agent still misses that wait, the start is tried
        # again (the agents' bytecode is then written, and the load may have eased).
        saved = os.environ.pop("PYTHONDONTWRITEBYTECODE", None)
        try:
            for attempt in range(1, START_ATTEMPTS + 1):
                try:
                    self._ray.init(
                        num_cpus=num_cpus,
                        include_dashboard=False,
                        object_store_memory=OBJECT_STORE_BYTES,
                        log_to_driver=False,
                        logging_level=logging.WARNING,
                        _temp_dir=self._temp_dir,
                    )
                    return
                except Exception as error:  # Ray raises a bare Exception on a failed start
                    self._ray.shutdown()
                    if attempt == START_ATTEMPTS:
                        raise RuntimeError(
                            f"the local Ray did not start ({attempt} attempts: {error}); "
                            f"its logs: {self._temp_dir}"
                        ) from error
        finally:
            if saved is not None:
                os.environ["PYTHONDONTWRITEBYTECODE"] = saved

    def info(self) -> dict[str, Any]:
        """``{"address", "num_cpus"}`` of summary.json's ``ray``."""
        return {"address": self.address, "num_cpus": self.num_cpus}

    def map(
        self,
        project: ProjectFiles,
        tasks: Sequence[RunTask],
        duration_s: float,
        events: list[tuple[float, str]],
        objective_text: str | None,
        *,
        should_stop: Callable[[], bool] = lambda: False,
    ) -> Generator[RunOutcome, None, None]:
        """Run every task on Ray; yield the outcomes as they finish.

        Closing the iterator early (or ``should_stop()`` turning true, checked every 0.2 s)
        cancels the tasks not yet finished.
        """
        ray = self._ray
        project_ref = ray.put(project)
        queue = list(reversed(tasks))
        in_flight: list[Any] = []
        # a local Ray of this engine runs `workers` tasks at a time by its CPU count: one
        # more queued per worker hides the round trip between a result and the next task
        limit = 2 * self.workers if self._temp_dir is not None else self.workers
        try:
            while queue or in_flight:
                while queue and len(in_flight) < limit:
                    index, spec = queue.pop()
                    in_flight.append(self._remote.remote(
                        index, project_ref, spec, duration_s, events, objective_text
                    ))
                done, in_flight = ray.wait(in_flight, num_returns=1, timeout=0.2)
                for ref in done:
                    yield ray.get(ref)
                if should_stop():
                    return
        finally:
            for ref in in_flight:
                ray.cancel(ref)

    def close(self) -> None:
        """Shut Ray down if this engine started or joined it; remove a local temp folder
        (kept when the start failed, for its logs)."""
        if self._owned:
            self._ray.shutdown()
            self._owned = False
        if self._temp_dir is not None:
            shutil.rmtree(self._temp_dir, ignore_errors=True)
            self._temp_dir = None

    def __enter__(self) -> RayEngine:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
