"""What the studio knows of a robot model beyond its URDF (:class:`RobotModelInfo`), the
four short names the studio started with (:data:`ROBOT_MODELS`), and where the installed
example-robot-data keeps its URDFs (:func:`example_robot_data_dir`).

The bottom layer of robot models: it imports nothing of the studio at run time, so that
the catalogue (:mod:`studio.robots.catalogue`) and the name resolution
(:mod:`studio.scene.models`) both build on it.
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


__all__ = ["ROBOT_MODELS", "RobotModelInfo", "example_robot_data_dir"]
