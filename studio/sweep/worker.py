"""One run of a sweep, as a Ray worker executes it: the project folder arrives as data.

The driver packs the project folder (``project.yaml``, the skill files, task packages,
URDFs: every file under it except hidden ones and ``.bak`` copies) into a
:class:`ProjectFiles` (bytes by relative path, with a digest) and puts it into Ray's
object store once; each worker process writes it into a temporary folder the first time
it sees that digest and reuses the folder for the next runs. A run is then exactly the
headless ``itasc-studio run`` of a copy of the spec with the run's values: build the
application (:func:`studio.project.io.build_application`), load the project's skills,
:func:`studio.run.run_application` with the sweep's events.
"""

from __future__ import annotations

import atexit
import hashlib
import math
import shutil
import tempfile
import time
import traceback
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = [
    "MAX_PROJECT_BYTES",
    "ProjectFiles",
    "RunOutcome",
    "execute_run",
    "pack_project",
    "warm_up",
]

#: Largest project folder a sweep ships to its workers [bytes].
MAX_PROJECT_BYTES = 64 * 1024 * 1024


@dataclass(frozen=True)
class ProjectFiles:
    """A project folder as data: ``files`` maps a relative POSIX path to its bytes."""

    name: str
    digest: str
    files: dict[str, bytes]


def pack_project(project_dir: Path) -> ProjectFiles:
    """Read the project folder (hidden files, ``__pycache__`` and ``*.bak`` left out).

    Raises:
        ValueError: the folder holds more than :data:`MAX_PROJECT_BYTES`.
    """
    root = Path(project_dir).resolve()
    files: dict[str, bytes] = {}
    total = 0
    for path in sorted(root.rglob("*")):
        relative = path.relative_to(root)
        if not path.is_file() or path.suffix == ".bak":
            continue
        if any(part.startswith(".") or part == "__pycache__" for part in relative.parts):
            continue
        data = path.read_bytes()
        total += len(data)
        if total > MAX_PROJECT_BYTES:
            raise ValueError(f"{root} holds more than {MAX_PROJECT_BYTES >> 20} MiB")
        files[relative.as_posix()] = data
    digest = hashlib.sha256()
    for name, data in files.items():
        digest.update(name.encode() + b"\0" + hashlib.sha256(data).digest())
    return ProjectFiles(root.name, digest.hexdigest()[:16], files)


#: Project folders this process has written, by digest (a worker keeps them for its life).
_FOLDERS: dict[str, Path] = {}


def _folder(project: ProjectFiles) -> Path:
    folder = _FOLDERS.get(project.digest)
    if folder is None or not folder.is_dir():
        parent = Path(tempfile.mkdtemp(prefix=f"itasc-sweep-{project.digest}-"))
        atexit.register(shutil.rmtree, parent, True)  # removed when the worker exits
        folder = parent / project.name
        for relative, data in project.files.items():
            target = folder / relative
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(data)
        _FOLDERS[project.digest] = folder
    return folder


def task_labels(name: str, units: Iterable[str]) -> list[str]:
    """The labels of a CC's figures in a sweep's results: its name when all its outputs
    share one unit, else one per unit, ``CC[m]`` and ``CC[rad]`` (metres and radians are
    never summed into one figure)."""
    kinds = sorted(set(units))
    return [name] if len(kinds) <= 1 else [f"{name}[{unit}]" for unit in kinds]


@dataclass(frozen=True)
class RunOutcome:
    """What a run sends back: the figures of its row (or the error) and its time.

    ``tasks`` is {CC: (rms_error, max_error, final_error)}; ``wall_s`` is the time of the
    headless run itself (build, skills, ticks) in the worker [s].
    """

    index: int
    objective: float
    tasks: dict[str, tuple[float, float, float]]
    saturations: int
    finite: bool
    wall_s: float
    error: str = ""


def _headless_run(
    folder: Path, spec_data: dict[str, Any], duration_s: float,
    events: list[tuple[float, str]],
) -> dict[str, Any]:
    from studio.project.io import build_application
    from studio.project.schema import ProjectSpec
    from studio.run import run_application
    from studio.skills.project import load_project_skills

    spec = ProjectSpec.model_validate(spec_data)
    app = build_application(spec, folder)
    supervisor = load_project_skills(folder, app, folder=spec.skills)
    result = run_application(
        app, duration_s, project_name=spec.name, skills=supervisor, events=events
    )
    return result.report


def execute_run(
    index: int,
    project: ProjectFiles,
    spec_data: dict[str, Any],
    duration_s: float,
    events: list[tuple[float, str]],
    objective_text: str | None,
) -> RunOutcome:
    """Run one setting and score it; an exception becomes the outcome's ``error``."""
    from studio.sweep.objective import default_objective, parse_objective

    started = time.perf_counter()
    try:
        report = _headless_run(_folder(project), spec_data, duration_s, events)
        objective = (
            parse_objective(objective_text)(report) if objective_text else default_objective(report)
        )
    except Exception as error:  # the sweep goes on: the row records why
        message = str(error).strip() or type(error).__name__
        last = traceback.extract_tb(error.__traceback__)[-1:]
        where = f" ({Path(last[0].filename).name}:{last[0].lineno})" if last else ""
        return RunOutcome(index, math.nan, {}, 0, False, time.perf_counter() - started,
                          f"{type(error).__name__}: {message}{where}")
    tasks = {}
    for name, entry in report["tasks"].items():
        units = sorted(entry["by_unit"])
        for label, unit in zip(task_labels(name, units), units, strict=True):
            errors = entry["by_unit"][unit]
            tasks[label] = (float(errors["rms_error"]), float(errors["max_error"]),
                            float(errors["final_error"]))
    return RunOutcome(
        index,
        float(objective),
        tasks,
        int(report["limit_saturations"]["total"]),
        bool(report["finite"]),
        time.perf_counter() - started,
    )


def warm_up(project: ProjectFiles, spec_data: dict[str, Any], hold_s: float) -> int:
    """Prepare a worker process before the sweep's clock starts: write the project folder,
    import the engine and build the project once; hold ``hold_s`` so that each of the
    warm-up tasks sent at once lands in its own worker. Returns the process id."""
    import os

    from studio.project.io import build_application
    from studio.project.schema import ProjectSpec

    started = time.perf_counter()
    build_application(ProjectSpec.model_validate(spec_data), _folder(project))
    time.sleep(max(0.0, hold_s - (time.perf_counter() - started)))
    return os.getpid()
