"""The catalogue of robot models the installed example-robot-data provides.

Every URDF under example-robot-data's ``robots/`` folder is one entry, addressed in a
project by its name (``robots[].model: xarm7``). The name is the file's stem (``xarm7``),
or the one given in :data:`CURATED` (``ur5`` for ``ur5_robot.urdf``), or, when two files
share a stem, the stem prefixed with the package (``ur_ur3``). :data:`CURATED` adds what the
URDF alone does not say: the category (arm, dual arm, mobile manipulator, legged,
humanoid, hand, aerial, other), the joints to lock (grippers, wheels, casters, fingers: by
regular expression over the joint names), a home configuration, the preferred end
effector and a planar base for mobile manipulators.

:func:`catalogue_sources` is cheap (it lists the files); :func:`catalogue` loads each model
with pinocchio (a few seconds for all, cached) for its DOF and end-effector candidates, and
keeps the reason of a model that cannot be loaded.
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

from studio.robots.model_info import ROBOT_MODELS, RobotModelInfo, example_robot_data_dir
from studio.robots.urdf_text import PlanarBase, UrdfError, read_urdf

#: Categories of models, in the order menus list them.
CATEGORIES = ("arm", "dual_arm", "mobile_manipulator", "humanoid", "legged", "hand",
              "aerial", "other")


@dataclass(frozen=True)
class Curated:
    """What the catalogue knows of a model beyond its URDF (see the module's docstring)."""

    category: str = "other"
    name: str = ""
    lock: str = ""
    lock_values: dict[str, float] = field(default_factory=dict)
    home: tuple[float, ...] = ()
    end_effector: str = ""
    planar_base: PlanarBase | None = None
    description: str = ""


_UR_HOME = (0.0, -1.571, 1.571, -1.571, -1.571, 0.0)
_PANDA = Curated("arm", lock=r"^panda_finger_joint[12]$", lock_values={".": 0.02},
                 home=ROBOT_MODELS["panda"].home, end_effector="panda_hand_tcp")
_HOLONOMIC = PlanarBase(linear_velocity=1.0, angular_velocity=1.0)
_TIAGO_BASE = PlanarBase(linear_velocity=1.0, angular_velocity=1.0)

#: Curated entries by URDF path relative to example-robot-data's ``robots/`` folder; a
#: folder prefix (ending in ``/``) gives the category of every file under it.
CURATED: dict[str, Curated] = {
    "panda_description/urdf/panda.urdf": replace(
        _PANDA, name="panda", description=ROBOT_MODELS["panda"].description),
    "panda_description/urdf/panda_collision.urdf": _PANDA,
    **{f"ur_description/urdf/ur{n}_robot.urdf": Curated(
        "arm", name=f"ur{n}", home=_UR_HOME, end_effector="tool0",
        description=ROBOT_MODELS[f"ur{n}"].description) for n in (3, 5, 10)},
    **{f"ur_description/urdf/ur{n}_{kind}.urdf": Curated("arm", home=_UR_HOME,
                                                         end_effector="tool0")
       for n in (3, 5, 10) for kind in ("joint_limited_robot", "gripper")},
    "ur_description/urdf/ur3.urdf": Curated("arm", home=_UR_HOME, end_effector="tool0"),
    "xarm_description/urdf/xarm7.urdf": Curated(
        "arm", home=(0.0, -0.5, 0.0, 0.7, 0.0, 1.2, 0.0), end_effector="link_eef",
        description="UFACTORY xArm7, 7 joints"),
    "z1_description/urdf/z1.urdf": Curated(
        "arm", lock=r"^jointGripper$", home=(0.0, 1.2, -1.0, -0.2, 0.0, 0.0),
        end_effector="gripperStator", description="Unitree Z1, 6 joints (gripper locked)"),
    "so_arm_description/urdf/so100.urdf": Curated(
        "arm", lock=r"^gripper$", home=(0.0, 1.0, -1.0, -0.5, 0.0), end_effector="jaw",
        description="SO-ARM100, 5 joints (gripper locked)"),
    "so_arm_description/urdf/so101.urdf": Curated(
        "arm", lock=r"^gripper$", home=(0.0, -1.0, 1.0, 0.5, 0.0),
        end_effector="gripper_frame_link", description="SO-101, 5 joints (gripper locked)"),
    "kinova_description/robots/kinova.urdf": Curated(
        "arm", home=(4.8, 2.9, 1.0, 4.2, 1.4, 1.3), end_effector="j2s6s200_end_effector",
        description="Kinova Jaco2 j2s6s200, 6 joints"),
    "talos_data/robots/talos_left_arm.urdf": Curated(
        "arm", lock=r"^gripper_left_joint$", home=(1.2, 1.5, -1.6, 1.7, -0.1, 0.3),
        end_effector="gripper_left_base_link", description="TALOS's left arm, 6 joints"),
    "baxter_description/urdf/baxter.urdf": Curated(
        "dual_arm", lock=r"_gripper_._finger_joint$", end_effector="left_gripper",
        description="Rethink Baxter, two 7-joint arms and a head (fingers locked)"),
    "pr2_description/urdf/pr2.urdf": Curated(
        "mobile_manipulator", planar_base=_HOLONOMIC, lock=r"gripper|wheel|caster",
        end_effector="l_gripper_tool_frame",
        description="Willow Garage PR2 on a planar base (x, y, yaw)"),
    **{f"tiago_description/robots/{stem}.urdf": Curated(
        "mobile_manipulator", planar_base=_TIAGO_BASE, lock=r"wheel|caster|^hand_|gripper",
        end_effector=ee, description=f"PAL TIAGo{suffix} on a planar base (x, y, yaw)")
       for stem, ee, suffix in (("tiago", "arm_tool_link", ""),
                                ("tiago_no_hand", "arm_tool_link", " (no hand)"),
                                ("tiago_dual", "arm_left_tool_link", " dual-arm"))},
    "tiago_pro_description/robots/tiago_pro.urdf": Curated(
        "mobile_manipulator", planar_base=_TIAGO_BASE, lock=r"wheel|caster|gripper",
        description="PAL TIAGo Pro on a planar base (x, y, yaw)"),
    "anymal_b_simple_description/robots/anymal.urdf": Curated("legged", name="anymal_b"),
    "anymal_c_simple_description/urdf/anymal.urdf": Curated("legged", name="anymal_c"),
    "talos_data/": Curated("humanoid"),
    **{f"{p}/": Curated("legged") for p in (
        "a1_description", "anymal_b_simple_description", "b1_description", "bolt_description",
        "go1_description", "go2_description", "hyq_description", "laikago_description",
        "quadruped_description", "solo_description")},
    **{f"{p}/": Curated("humanoid") for p in (
        "alex_description", "alexander_description", "centauro_description", "g1_description",
        "human_description", "icub_description", "romeo_description",
        "simple_humanoid_description")},
    **{f"{p}/": Curated("hand") for p in ("allegro_hand_description", "finger_edu_description")},
    **{f"{p}/": Curated("aerial") for p in ("borinot_description", "hector_description",
                                            "hextilt_description", "iris_description")},
}


@dataclass(frozen=True)
class CatalogueSource:
    """A catalogue entry before loading: its name, URDF and curated information."""

    name: str
    urdf: Path
    relative: str
    curated: Curated

    def model_info(self) -> RobotModelInfo:
        """The :class:`RobotModelInfo` to load this model with (locks from the URDF's joint
        names; raises :class:`UrdfError` for a URDF that is not valid)."""
        locked: tuple[str, ...] = ()
        values: tuple[float, ...] = ()
        if self.curated.lock:
            pattern = re.compile(self.curated.lock)
            document = read_urdf(self.urdf)
            movable = [str(j.get("name")) for j in document.root.findall("joint")
                       if j.get("type") not in ("fixed", None)]
            locked = tuple(n for n in movable if pattern.search(n))
            value = self.curated.lock_values.get(".", 0.0)
            values = tuple(value for _ in locked)
        return RobotModelInfo(
            short_name=self.name, urdf=self.relative, locked_joints=locked,
            locked_values=values, home=self.curated.home,
            description=self.curated.description, planar_base=self.curated.planar_base,
            mesh_root=example_robot_data_dir().parent,
        )


def _curated(relative: str) -> Curated:
    if relative in CURATED:
        return CURATED[relative]
    folder = relative.split("/", 1)[0] + "/"
    return CURATED.get(folder, Curated())


@functools.lru_cache(maxsize=1)
def catalogue_sources() -> dict[str, CatalogueSource]:
    """Every URDF of example-robot-data by catalogue name (no model is loaded)."""
    root = example_robot_data_dir()
    files = sorted(root.rglob("*.urdf"))
    chosen = {_curated(f.relative_to(root).as_posix()).name for f in files} - {""}
    stems: dict[str, int] = {}
    for file in files:
        stems[file.stem] = stems.get(file.stem, 0) + 1
    sources: dict[str, CatalogueSource] = {}
    for file in files:
        relative = file.relative_to(root).as_posix()
        curated = _curated(relative)
        name = curated.name or file.stem
        if not curated.name and (stems[file.stem] > 1 or name in chosen or name in sources):
            package = relative.split("/", 1)[0].removesuffix("_description")
            name = f"{package.removesuffix('_data')}_{file.stem}"
        sources[name] = CatalogueSource(name, file, relative, curated)
    return sources


def find_source(name: str) -> CatalogueSource | None:
    """The catalogue entry named ``name`` (None: there is none)."""
    try:
        return catalogue_sources().get(name)
    except FileNotFoundError:
        return None


__all__ = ["CATEGORIES", "CURATED", "CatalogueSource", "Curated", "UrdfError",
           "catalogue_sources", "find_source"]
