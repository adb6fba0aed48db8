"""Importing the iTaSC 2.0 Lua configuration (``itasc_configuration.lua``) as a project.

Two jobs, two modules: :mod:`studio.project.lua_sandbox` runs the file (a sandboxed Lua in
a worker process with a hard time and memory limit) and records its configuration calls,
every value checked; :mod:`studio.project.lua_convert` turns the calls into a project,
listing what it had to assume. This module writes and validates the project
(:func:`import_lua`).

The ``entry`` function of the returned ``rfsm.simple_state`` is called once; the calls it
makes are recorded with their line and become the project's robots, objects, object
frames, VKCs (cartesian unless ``--vkc NAME=CHAIN``), constraint-controllers (all feature
coordinates, active unless ``--inactive``, ``kp`` 10 unless ``--kp``, no trajectory = hold
the pose they start at) and solver, under the file's names.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from studio.project.files import atomic_write_text
from studio.project.lua_convert import (
    Assumption,
    ImportChoices,
    assumptions_of,
    parse_mapping,
    project_from_configuration,
    project_text,
)
from studio.project.lua_sandbox import (
    MAX_INSTRUCTIONS,
    MAX_MEMORY,
    Call,
    Configuration,
    LuaImportError,
    run_configuration,
)
from studio.project.paths import is_path_like


@dataclass(frozen=True)
class LuaImport:
    """A written project and the assumptions it was made with (also in its comments)."""

    path: Path
    assumptions: tuple[Assumption, ...]


def _models_in(out: Path, robots: Mapping[str, str]) -> dict[str, str]:
    """Robot models with URDF paths made relative to the project folder ``out`` (a URDF
    must lie inside the project: studio.project.paths)."""
    root = out.resolve()
    models: dict[str, str] = {}
    for name, model in robots.items():
        if is_path_like(model):
            resolved = Path(model).resolve()
            if not resolved.is_relative_to(root):
                raise LuaImportError(
                    f"--robots {name}={model}: the URDF must lie inside the project folder "
                    f"{out} (copy it there)"
                )
            model = resolved.relative_to(root).as_posix()
        models[name] = model
    return models


def import_lua_project(
    path: Path,
    robots: Mapping[str, str],
    out: Path,
    *,
    segments: Mapping[str, str] | None = None,
    choices: ImportChoices | None = None,
    force: bool = False,
) -> LuaImport:
    """Run a Lua configuration and write the project it describes to ``out/project.yaml``,
    the assumptions made listed at its top.

    The written project is validated (and built); if it does not validate the file is
    removed again (or the previous one restored) and the problems are raised.

    Raises:
        LuaImportError: the file fails, or the calls do not make a valid project.
    """
    from studio.project.validation import validate_document
    from studio.project.yaml_io import PROJECT_FILE, ProjectDocument

    target = out / PROJECT_FILE
    if target.exists() and not force:
        raise LuaImportError(f"{target} exists already (pass --force to overwrite it)")
    choices = choices or ImportChoices()
    config = run_configuration(path)
    models = _models_in(out, robots)
    data = project_from_configuration(config, models, segments, project_dir=out,
                                      choices=choices)
    assumptions = tuple(assumptions_of(data, choices))
    text = project_text(data, path.name, assumptions)
    out.mkdir(parents=True, exist_ok=True)
    previous = target.read_bytes() if target.exists() else None
    atomic_write_text(target, text, backup=previous is not None)
    issues = validate_document(ProjectDocument.load(out), build=True)
    if issues:
        if previous is None:
            target.unlink()
        else:
            atomic_write_text(target, previous.decode("utf-8"), backup=False)
        raise LuaImportError("\n".join(str(issue) for issue in issues))
    return LuaImport(target, assumptions)


def import_lua(
    path: Path,
    robots: Mapping[str, str],
    out: Path,
    *,
    segments: Mapping[str, str] | None = None,
    choices: ImportChoices | None = None,
    force: bool = False,
) -> Path:
    """:func:`import_lua_project`, returning the project file's path."""
    return import_lua_project(path, robots, out, segments=segments, choices=choices,
                              force=force).path


__all__ = [
    "MAX_INSTRUCTIONS",
    "MAX_MEMORY",
    "Assumption",
    "Call",
    "Configuration",
    "ImportChoices",
    "LuaImport",
    "LuaImportError",
    "import_lua",
    "import_lua_project",
    "parse_mapping",
    "run_configuration",
]
