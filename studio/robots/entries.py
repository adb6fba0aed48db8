"""The loaded catalogue: each model's DOF, joints and end-effector candidates.

The end-effector candidates of a model are the frames at the tips of its kinematic tree:
frames on a *leaf* joint of the controlled model (a joint no other joint hangs from) that no
other frame hangs from, the curated end effector first.
"""

from __future__ import annotations

import functools
from dataclasses import asdict, dataclass
from typing import Any

import pinocchio as pin

from studio.robots.catalogue import CATEGORIES, CatalogueSource, catalogue_sources
from studio.scene.robot import Robot

#: Most end-effector candidates listed per model.
MAX_END_EFFECTORS = 8


@dataclass(frozen=True)
class RobotEntry:
    """One model of the catalogue.

    Attributes:
        name: what a project writes in ``robots[].model``.
        category: one of :data:`~studio.robots.catalogue.CATEGORIES`.
        dof: controlled joints (locked joints removed, planar base included); 0 when the
            model cannot be loaded.
        end_effectors: end-effector frame candidates, the preferred one first.
        joints: names of the controlled joints.
        source: the URDF, relative to example-robot-data's ``robots/`` folder.
        description: one line for menus.
        mobile_base: whether the model has a planar base (x, y, yaw joints).
        error: why the model cannot be used ("" when it can).
    """

    name: str
    category: str
    dof: int
    end_effectors: tuple[str, ...]
    joints: tuple[str, ...]
    source: str
    description: str
    mobile_base: bool
    error: str = ""

    def as_dict(self) -> dict[str, Any]:
        """Plain data (JSON) of the entry."""
        data = asdict(self)
        data["end_effectors"] = list(self.end_effectors)
        data["joints"] = list(self.joints)
        return data


def end_effector_candidates(model: pin.Model, preferred: str = "") -> tuple[str, ...]:
    """Frames at the tips of ``model``'s tree (see the module's docstring)."""
    parents = {int(j) for j in model.parents[1:]}
    leaves = {j for j in range(1, model.njoints) if j not in parents}
    hung = {int(f.parentFrame) for f in model.frames}
    tips = [str(f.name) for i, f in enumerate(model.frames)
            if int(f.parentJoint) in leaves and i not in hung and f.name != "universe"]
    if preferred and model.existFrame(preferred):
        tips = [preferred, *(t for t in tips if t != preferred)]
    return tuple(tips[:MAX_END_EFFECTORS])


def load_entry(source: CatalogueSource) -> RobotEntry:
    """Load one model of the catalogue; a model that cannot be loaded keeps its reason."""
    curated = source.curated
    description = curated.description or f"{source.name} ({source.relative})"
    try:
        robot = Robot.from_model_name(source.name, source.name)
    except ValueError as error:
        return RobotEntry(source.name, curated.category, 0, (), (), source.relative,
                          description, curated.planar_base is not None, str(error))
    return RobotEntry(
        source.name, curated.category, robot.n_joints,
        end_effector_candidates(robot.model, curated.end_effector), tuple(robot.joint_names),
        source.relative, description, curated.planar_base is not None,
    )


@functools.lru_cache(maxsize=1)
def catalogue() -> tuple[RobotEntry, ...]:
    """Every model of example-robot-data, loaded, by category then name (cached)."""
    entries = [load_entry(source) for source in catalogue_sources().values()]
    return tuple(sorted(entries, key=lambda e: (CATEGORIES.index(e.category), e.name)))


def entry(name: str) -> RobotEntry | None:
    """The loaded entry of model ``name`` (None: not in the catalogue)."""
    source = catalogue_sources().get(name)
    return None if source is None else _entry_cached(name)


@functools.lru_cache(maxsize=128)
def _entry_cached(name: str) -> RobotEntry:
    return load_entry(catalogue_sources()[name])


def format_catalogue(entries: tuple[RobotEntry, ...]) -> str:
    """A table of the catalogue for the terminal."""
    lines = [f"{'name':<26} {'category':<19} {'DOF':>3}  end effector · source"]
    for item in entries:
        if item.error:
            lines.append(f"{item.name:<26} {item.category:<19} {'-':>3}  cannot be loaded: "
                         f"{item.error}")
            continue
        ee = item.end_effectors[0] if item.end_effectors else "-"
        lines.append(f"{item.name:<26} {item.category:<19} {item.dof:>3}  {ee} · {item.source}")
    return "\n".join(lines)


__all__ = ["MAX_END_EFFECTORS", "RobotEntry", "catalogue", "end_effector_candidates", "entry",
           "format_catalogue", "load_entry"]
