"""Registry of ready robot models (from the ``example-robot-data`` package).

Robots are addressed by a short name (``panda``, ``ur5``) or by a URDF path. The short
names carry what the URDF alone does not say: which joints to lock (the Panda's fingers)
and a sensible home configuration.
"""

from __future__ import annotations

import sys
import sysconfig
from dataclasses import dataclass, field
from pathlib import Path


@dataclass(frozen=True)
class RobotModelInfo:
    """A ready robot model.

    Attributes:
        short_name: the name used in projects (``panda``).
        urdf: path of the URDF relative to example-robot-data's ``robots/`` folder.
        locked_joints: joints removed from the controlled model (held at ``locked_values``).
        home: joint positions [rad, m] of the controlled joints used when a project gives none.
        description: one line for menus.
    """

    short_name: str
    urdf: str
    locked_joints: tuple[str, ...] = ()
    home: tuple[float, ...] = ()
    description: str = ""
    locked_values: tuple[float, ...] = field(default=())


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

    Raises:
        ValueError: neither a known short name nor an existing ``.urdf`` file.
    """
    if model in ROBOT_MODELS:
        info = ROBOT_MODELS[model]
        return example_robot_data_dir() / info.urdf, info
    path = Path(model)
    if not path.is_absolute() and project_dir is not None:
        path = project_dir / path
    if path.suffix.lower() == ".urdf" and path.is_file():
        return path, RobotModelInfo(short_name=path.stem, urdf=str(path))
    known = ", ".join(sorted(ROBOT_MODELS))
    raise ValueError(
        f"unknown robot model {model!r}: use a short name ({known}) or the path of a .urdf file"
    )
