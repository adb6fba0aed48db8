"""Registry of ready robot models (from the ``example-robot-data`` package).

Robots are addressed by a short name (``panda``, ``ur5``), by the name of any model of the
catalogue of example-robot-data (``xarm7``, ``pr2``: :mod:`studio.robots.catalogue`) or by a
URDF path. The names carry what the URDF alone does not say: which joints to lock (the
Panda's fingers), a sensible home configuration, a planar base for a mobile manipulator.

A URDF path of a project is resolved inside the project folder, and so are the mesh files
it names (``mesh_root``); a model of example-robot-data finds its meshes inside that
package's share folder.
"""

from __future__ import annotations

from pathlib import Path

from studio.project.paths import inside_project
from studio.robots.catalogue import find_source
from studio.robots.model_info import ROBOT_MODELS, RobotModelInfo, example_robot_data_dir


def resolve_robot_model(model: str, project_dir: Path | None = None) -> tuple[Path, RobotModelInfo]:
    """Turn a short name or a URDF path into the URDF file and its model information.

    A path is taken relative to ``project_dir`` when it is not absolute.

    A relative path with a ``project_dir`` must stay inside it (links followed), and the
    project folder is then the ``mesh_root``; an absolute path (the Python API) finds its
    meshes in example-robot-data's share folder when it lies there, else in its own folder.

    Raises:
        ValueError: neither a known name nor an existing ``.urdf`` file, or a path that
            leaves the project folder.
    """
    if model in ROBOT_MODELS:
        source = find_source(model)
        if source is not None:
            return source.urdf, source.model_info()
        info = ROBOT_MODELS[model]
        return example_robot_data_dir() / info.urdf, info
    source = find_source(model)
    if source is not None:
        return source.urdf, source.model_info()
    path = Path(model)
    mesh_root: Path | None = None
    if not path.is_absolute() and project_dir is not None:
        path = inside_project(project_dir, model, "robot model")
        mesh_root = project_dir
    elif path.is_absolute():
        try:
            share = example_robot_data_dir().parent
        except FileNotFoundError:
            share = None
        if share is not None and path.resolve().is_relative_to(share.resolve()):
            mesh_root = share
    if path.suffix.lower() == ".urdf" and path.is_file():
        return path, RobotModelInfo(short_name=path.stem, urdf=str(path), mesh_root=mesh_root)
    known = ", ".join(sorted(ROBOT_MODELS))
    raise ValueError(
        f"unknown robot model {model!r}: use a short name ({known}), a model of "
        "`itasc-studio robots` or the path of a .urdf file"
    )


__all__ = ["ROBOT_MODELS", "RobotModelInfo", "example_robot_data_dir", "resolve_robot_model"]
