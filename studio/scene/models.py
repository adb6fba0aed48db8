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

import sys
import sysconfig
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from studio.robots.urdf_text import PlanarBase


@dataclass(frozen=True)
class RobotModelInfo:
    """A ready robot model.

    Attributes:
        short_name: the name used in projects (``panda``).
        urdf: path of the URDF relative to example-robot-data's ``robots/`` folder.
        locked_joints: joints removed from the controlled model (held at ``locked_values``).
        home: joint positions [rad, m] of the controlled joints used when a project gives none.
        description: one line for menus.
        planar_base: a mobile base (x, y, yaw joints) added in front of the URDF's root.
        mesh_root: the folder the URDF's mesh files must lie in (None: the URDF's folder).
    """

    short_name: str
    urdf: str
    locked_joints: tuple[str, ...] = ()
    home: tuple[float, ...] = ()
    description: str = ""
    locked_values: tuple[float, ...] = field(default=())
    planar_base: PlanarBase | None = None
    mesh_root: Path | None = None


ROBOT_MODELS: dict[str, RobotModelInfo] = {
    info.short_name: info
    for info in (
        RobotModelInfo(
            "panda",
            "panda_description/urdf/panda.urdf",
            locked_joints=("panda_finger_joint1", "panda_finger_joint2"),
            locked_values=(0.02, 0.02),
            home=(0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785),
            description="Franka Emika Panda, 7 joints (fingers locked)",
        ),
        RobotModelInfo(
            "ur5",
            "ur_description/urdf/ur5_robot.urdf",
            home=(0.0, -1.571, 1.571, -1.571, -1.571, 0.0),
            description="Universal Robots UR5, 6 joints",
        ),
        RobotModelInfo(
            "ur3",
            "ur_description/urdf/ur3_robot.urdf",
            home=(0.0, -1.571, 1.571, -1.571, -1.571, 0.0),
            description="Universal Robots UR3, 6 joints",
        ),
        RobotModelInfo(
            "ur10",
            "ur_description/urdf/ur10_robot.urdf",
            home=(0.0, -1.571, 1.571, -1.571, -1.571, 0.0),
            description="Universal Robots UR10, 6 joints",
        ),
    )
}


def example_robot_data_dir() -> Path:
    """Return the ``robots/`` folder of the installed ``example-robot-data`` package.

    Raises:
        FileNotFoundError: the package is not installed in this Python environment.
    """
    relative = Path("cmeel.prefix") / "share" / "example-robot-data" / "robots"
    candidates = [Path(sysconfig.get_paths()["purelib"]), *(Path(p) for p in sys.path if p)]
    for base in candidates:
        path = base / relative
        if path.is_dir():
            return path
    raise FileNotFoundError(
        "example-robot-data is not installed (no cmeel.prefix/share/example-robot-data/robots "
        "on sys.path); install the project with its dependencies"
    )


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
    from studio.robots.catalogue import find_source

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
        from studio.project.paths import inside_project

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
