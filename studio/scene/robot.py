"""A velocity-controlled robot: a pinocchio model placed in the world.

The robot's base pose ``T_world_base`` is baked into the pinocchio model (the placements of
everything attached to the model's universe are premultiplied by it), so pinocchio's
"world" *is* the scene's world: forward kinematics and ``WORLD`` Jacobians come out in scene
coordinates without any per-tick correction.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from studio.robots.urdf_text import UrdfError, prepared_urdf_text, read_urdf, renamed_joint
from studio.scene.models import RobotModelInfo, resolve_robot_model
from studio.spatial import FloatArray


class Robot:
    """A robot of the scene with joint coordinates ``q``.

    Attributes:
        name: the robot's name in the scene (``Robot``).
        model: pinocchio model (controlled joints only, base pose baked in).
        data: pinocchio data used by the control tick.
        joint_names: names of the controlled joints, in the order of ``q``.
        lower, upper: joint position limits [rad or m] from the URDF (±inf when absent).
        velocity_limit: joint velocity limits [rad/s or m/s] from the URDF (inf when absent).
        home: default joint positions [rad or m].
    """

    def __init__(
        self,
        name: str,
        model: pin.Model,
        *,
        T_world_base: pin.SE3 | None = None,
        home: FloatArray | None = None,
        source: str = "",
    ) -> None:
        if model.nq != model.nv:
            raise ValueError(
                f"robot {name!r}: joints with nq != nv (continuous or free joints) are not "
                f"supported yet (nq={model.nq}, nv={model.nv})"
            )
        if model.nq == 0:
            raise ValueError(f"robot {name!r} has no joints: add it as an object instead")
        self.name = name
        self.model = model
        self.source = source
        self.joint_names: list[str] = [str(n) for n in model.names[1:]]
        self.n_joints = int(model.nq)
        self.lower = np.where(
            model.lowerPositionLimit < model.upperPositionLimit, model.lowerPositionLimit, -np.inf
        ).astype(float)
        self.upper = np.where(
            model.lowerPositionLimit < model.upperPositionLimit, model.upperPositionLimit, np.inf
        ).astype(float)
        self.velocity_limit = np.where(model.velocityLimit > 0, model.velocityLimit, np.inf).astype(
            float
        )
        if home is None:
            home = np.clip(pin.neutral(model), self.lower, self.upper)
        home = np.asarray(home, dtype=float)
        if home.shape != (self.n_joints,):
            raise ValueError(
                f"robot {name!r}: home configuration needs {self.n_joints} values "
                f"({', '.join(self.joint_names)}), got {home.shape[0]}"
            )
        self.home = home
        self._T_world_base = pin.SE3.Identity()
        self.data = model.createData()
        if T_world_base is not None:
            self.set_base_pose(T_world_base)

    # ----------------------------------------------------------------------------- loading
    @classmethod
    def from_model_name(
        cls,
        name: str,
        model: str,
        *,
        T_world_base: pin.SE3 | None = None,
        home: FloatArray | None = None,
        project_dir: Path | None = None,
    ) -> Robot:
        """Load a robot by short name (``panda``, ``ur5``) or URDF path."""
        urdf, info = resolve_robot_model(model, project_dir)
        pin_model = load_urdf_model(urdf, info)
        if home is None and info.home:
            home = np.asarray(info.home, dtype=float)
        return cls(name, pin_model, T_world_base=T_world_base, home=home, source=model)

    # ------------------------------------------------------------------------------ frames
    @property
    def T_world_base(self) -> pin.SE3:
        """Pose of the robot's base (the URDF root) in the world."""
        return self._T_world_base.copy()

    def set_base_pose(self, T_world_base: pin.SE3) -> None:
        """Move the robot's base; re-bakes the placements of everything on the universe."""
        delta = T_world_base * self._T_world_base.inverse()
        for joint_id in range(1, self.model.njoints):
            if self.model.parents[joint_id] == 0:
                placement = self.model.jointPlacements[joint_id]
                new = delta * placement
                placement.rotation = new.rotation
                placement.translation = new.translation
        for frame in self.model.frames:
            if frame.parentJoint == 0 and frame.name != "universe":
                new = delta * frame.placement
                frame.placement = new
        self._T_world_base = T_world_base.copy()

    def segments(self) -> list[str]:
        """Names of the links and frames an object frame can be attached to."""
        return [str(f.name) for f in self.model.frames if f.name != "universe"]

    def has_segment(self, segment: str) -> bool:
        """Whether ``segment`` names a link or frame of the robot."""
        return bool(self.model.existFrame(segment))

    def add_frame(self, name: str, segment: str, T_segment_frame: pin.SE3) -> int:
        """Attach a new operational frame to ``segment`` with a fixed offset; returns its id."""
        if not self.has_segment(segment):
            raise ValueError(
                f"robot {self.name!r} has no segment {segment!r}; its segments are: "
                + ", ".join(self.segments())
            )
        parent_id = self.model.getFrameId(segment)
        parent = self.model.frames[parent_id]
        frame = pin.Frame(
            f"{name}",
            parent.parentJoint,
            parent_id,
            parent.placement * T_segment_frame,
            pin.OP_FRAME,
        )
        frame_id = int(self.model.addFrame(frame, False))
        self.data = self.model.createData()
        return frame_id

    def set_frame_offset(self, frame_id: int, segment: str, T_segment_frame: pin.SE3) -> None:
        """Change the fixed offset of a frame added with :meth:`add_frame`."""
        parent = self.model.frames[self.model.getFrameId(segment)]
        self.model.frames[frame_id].placement = parent.placement * T_segment_frame

    # ----------------------------------------------------------------------- control tick
    def update_kinematics(self, q: FloatArray) -> None:
        """Forward kinematics and joint Jacobians at ``q`` (one pass per tick)."""
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)

    def frame_pose(self, frame_id: int) -> pin.SE3:
        """``T_world_frame`` after :meth:`update_kinematics`."""
        return self.data.oMf[frame_id]

    def frame_jacobian_world(self, frame_id: int) -> FloatArray:
        """Spatial Jacobian (6 × n) of a frame in the world (pinocchio ``WORLD``).

        Maps ``q̇`` to the frame's spatial twist ``[v; ω]`` expressed in world coordinates,
        ``v`` being the velocity of the body point that coincides with the world origin.
        """
        return np.asarray(pin.getFrameJacobian(self.model, self.data, frame_id, pin.WORLD))


@dataclass(frozen=True)
class UrdfModels:
    """The pinocchio models of a URDF as the studio prepares them.

    Attributes:
        full: the model of every joint (continuous joints as unlimited revolute joints, the
            planar base's joints first when there is one).
        model: the controlled model (``full`` with the locked joints removed).
        text: the prepared URDF text (mesh paths resolved inside the mesh root), from
            which collision and visual geometry are built.
        locked_ids: joint ids of ``full`` removed in ``model``.
        reference: configuration of ``full`` holding the locked joints' values.
    """

    full: pin.Model
    model: pin.Model
    text: str
    locked_ids: tuple[int, ...]
    reference: FloatArray


def prepared_urdf(urdf: Path, info: RobotModelInfo) -> str:
    """The prepared text of ``urdf`` (checked; continuous joints, planar base and mesh paths
    confined to ``info.mesh_root`` as in :func:`studio.robots.urdf_text.prepared_urdf_text`):
    what every reader of a robot's URDF (model, collision and visual geometry) reads.

    Raises:
        UrdfError: ``cannot load URDF file:line: why``.
    """
    mesh_root = info.mesh_root if info.mesh_root is not None else urdf.parent
    try:
        return prepared_urdf_text(read_urdf(urdf), info.planar_base, mesh_root)
    except UrdfError as error:
        raise UrdfError(f"cannot load URDF {error}") from None


def build_urdf_models(urdf: Path, info: RobotModelInfo) -> UrdfModels:
    """Read, check and prepare ``urdf`` (:mod:`studio.robots.urdf_text`), then build its
    pinocchio models, locking ``info.locked_joints``.

    Raises:
        UrdfError: the URDF is not valid (``file:line: why``), a mesh lies outside the
            mesh root, or pinocchio cannot build it (the file and pinocchio's reason).
    """
    text = prepared_urdf(urdf, info)
    try:
        full = pin.buildModelFromXML(text)
    except (RuntimeError, ValueError) as error:
        raise UrdfError(f"cannot load URDF {urdf}: pinocchio refuses it: {error}") from None
    reference = pin.neutral(full)
    locked_ids = []
    for joint_name, value in zip(info.locked_joints, info.locked_values, strict=False):
        joint_id = full.getJointId(joint_name)
        if joint_id >= full.njoints:
            joint_id = full.getJointId(renamed_joint(joint_name))
        if joint_id >= full.njoints:
            raise UrdfError(f"cannot load URDF {urdf}: joint {joint_name!r} to lock does not "
                            "exist")
        locked_ids.append(joint_id)
        reference[full.idx_qs[joint_id]] = value
    model = pin.buildReducedModel(full, locked_ids, reference) if locked_ids else full
    return UrdfModels(full, model, text, tuple(locked_ids), reference)


def load_urdf_model(urdf: Path, info: RobotModelInfo) -> pin.Model:
    """Build the controlled pinocchio model of a URDF (see :func:`build_urdf_models`)."""
    return build_urdf_models(urdf, info).model
