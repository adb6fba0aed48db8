"""The structure of a virtual kinematic chain: its 1-DOF virtual joints from o1 to o2.

A chain is an ordered list of revolute or prismatic virtual joints, each about an axis
(``x`` … ``-z``) of its frame after a fixed offset ``T_before``, then a fixed ``T_tip`` to
o2: ``T_o1_o2(χf) = Π_i (T_before_i · M_i(χf_i)) · T_tip``. :meth:`ChainDefinition.build_model`
makes it a small pinocchio model whose "world" is o1 (:mod:`studio.tasks.vkc` evaluates
it; :mod:`studio.tasks.compiled_chain` evaluates the same chain in one numba call).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import pinocchio as pin

from studio.spatial import FloatArray

JointKind = Literal["translation", "rotation"]
AXES: dict[str, tuple[float, float, float]] = {
    "x": (1.0, 0.0, 0.0),
    "y": (0.0, 1.0, 0.0),
    "z": (0.0, 0.0, 1.0),
    "-x": (-1.0, 0.0, 0.0),
    "-y": (0.0, -1.0, 0.0),
    "-z": (0.0, 0.0, -1.0),
}


@dataclass(frozen=True)
class VirtualJoint:
    """One 1-DOF virtual joint of a chain.

    Attributes:
        name: the feature coordinate's name (``x``, ``theta``, ``d``).
        kind: ``translation`` (value in m) or ``rotation`` (value in rad).
        axis: ``x``, ``y``, ``z``, ``-x``, ``-y`` or ``-z`` of the joint's frame.
        T_before: fixed offset from the previous joint's frame (or o1) to this joint.
    """

    name: str
    kind: JointKind
    axis: str = "z"
    T_before: pin.SE3 = field(default_factory=pin.SE3.Identity)

    def __post_init__(self) -> None:
        if self.kind not in ("translation", "rotation"):
            raise ValueError(
                f"virtual joint {self.name!r}: kind must be 'translation' or 'rotation', "
                f"got {self.kind!r}"
            )
        if self.axis not in AXES:
            raise ValueError(
                f"virtual joint {self.name!r}: axis must be one of {', '.join(AXES)}, "
                f"got {self.axis!r}"
            )

    @property
    def angular(self) -> bool:
        """Whether the coordinate is an angle (its errors are wrapped)."""
        return self.kind == "rotation"

    def pinocchio_joint(self) -> pin.JointModel:
        """The pinocchio joint model of this virtual joint."""
        aligned = {
            ("translation", "x"): pin.JointModelPX,
            ("translation", "y"): pin.JointModelPY,
            ("translation", "z"): pin.JointModelPZ,
            ("rotation", "x"): pin.JointModelRX,
            ("rotation", "y"): pin.JointModelRY,
            ("rotation", "z"): pin.JointModelRZ,
        }
        if (self.kind, self.axis) in aligned:
            return aligned[(self.kind, self.axis)]()
        axis = np.array(AXES[self.axis])
        if self.kind == "translation":
            return pin.JointModelPrismaticUnaligned(axis)
        return pin.JointModelRevoluteUnaligned(axis)


InitialGuess = Callable[[pin.SE3], FloatArray]


@dataclass(frozen=True)
class ChainDefinition:
    """The structure of a VKC: its virtual joints from o1 to o2.

    Attributes:
        name: the chain's type name (``cartesian``, ``laser_on_plane``, or a user's).
        joints: the virtual joints in order from o1 to o2 (at least 6).
        T_tip: fixed offset from the last joint's frame to o2.
        description: what the feature coordinates mean, for menus and docs.
        initial_guess: optional closed-form ``χf`` for a relative pose ``T_o1_o2`` used to
            close the loop the first time (otherwise Levenberg–Marquardt from zeros).
    """

    name: str
    joints: tuple[VirtualJoint, ...]
    T_tip: pin.SE3 = field(default_factory=pin.SE3.Identity)
    description: str = ""
    initial_guess: InitialGuess | None = None

    def __post_init__(self) -> None:
        if len(self.joints) < 6:
            raise ValueError(
                f"chain {self.name!r} has {len(self.joints)} virtual joints; a VKC needs at least "
                "6 so that it can reach every relative pose"
            )
        names = [joint.name for joint in self.joints]
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise ValueError(f"chain {self.name!r}: duplicate feature coordinate {duplicates}")

    @property
    def feature_names(self) -> list[str]:
        """Names of the feature coordinates, in chain order."""
        return [joint.name for joint in self.joints]

    @property
    def angular(self) -> FloatArray:
        """Boolean mask (as 0/1 floats) of the angular feature coordinates."""
        return np.array([1.0 if joint.angular else 0.0 for joint in self.joints])

    def build_model(self) -> tuple[pin.Model, int]:
        """A pinocchio model of the chain (universe = o1) and the id of its tip frame (o2)."""
        model = pin.Model()
        model.name = self.name
        parent = 0
        for joint in self.joints:
            parent = model.addJoint(parent, joint.pinocchio_joint(), joint.T_before, joint.name)
        tip = model.addFrame(pin.Frame("o2", parent, 0, self.T_tip, pin.OP_FRAME), False)
        model.lowerPositionLimit[:] = -np.inf
        model.upperPositionLimit[:] = np.inf
        return model, int(tip)
