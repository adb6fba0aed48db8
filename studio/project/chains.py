"""Custom VKC chains of a project: a ``VKCSpec`` joint list → a :class:`ChainDefinition`.

A custom chain (``chain: custom``, docs/projects.md) lists its virtual joints from o1 to
o2; joint ``i`` sits at ``T_before_i`` in the frame of joint ``i−1`` (o1 for the first),
so that ``T_o1_o2(χf) = Π_i (T_before_i · M_i(χf_i)) · T_tip`` with ``M_i`` the joint's
motion (a translation [m] along, or a rotation [rad] about, its axis).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from studio.project.schema import CUSTOM_CHAIN, Pose, VKCSpec
from studio.spatial import pose_from_xyz_rpy
from studio.tasks.vkc import ChainDefinition, VirtualJoint

#: Generic feature coordinates (no special angles) at which :func:`structural_rank` looks.
_GENERIC = (0.31, -0.47, 0.73, 0.29, -0.61, 0.53, 0.37, -0.43, 0.67, 0.23, -0.59, 0.41)


def _pose(pose: Pose | None) -> pin.SE3:
    if pose is None:
        return pin.SE3.Identity()
    return pose_from_xyz_rpy(pose.xyz, pose.rpy)


def custom_chain(vkc: VKCSpec) -> ChainDefinition:
    """The chain definition of a VKC with ``joints`` (named after the VKC).

    Raises:
        ValueError: the VKC has no joint list, or the chain is not a valid chain (fewer
            than 6 joints, duplicate names).
    """
    if vkc.joints is None:
        raise ValueError(f"VKC {vkc.name!r}: chain {CUSTOM_CHAIN!r} needs a joint list (joints)")
    joints = tuple(
        VirtualJoint(joint.name, joint.kind, joint.axis, T_before=_pose(joint.T_before))
        for joint in vkc.joints
    )
    names = ", ".join(joint.name for joint in joints)
    return ChainDefinition(
        f"{CUSTOM_CHAIN}:{vkc.name}",
        joints,
        T_tip=_pose(vkc.tip),
        description=f"custom chain: {names}",
    )


def structural_rank(chain: ChainDefinition) -> int:
    """Rank of ``Jf`` (6 × nf) at generic feature coordinates.

    Below 6 the chain cannot move o2 in every direction at (almost) any ``χf``: e.g. six
    rotations about axes through one point never translate o2. A rank-6 chain may still
    be singular at special values (``ry = ±π/2`` of the cartesian chain).
    """
    model, tip = chain.build_model()
    data = model.createData()
    n = len(chain.joints)
    chi = np.array([_GENERIC[i % len(_GENERIC)] * (1 + i // len(_GENERIC)) for i in range(n)])
    pin.computeJointJacobians(model, data, chi)
    pin.updateFramePlacement(model, data, tip)
    jacobian = np.asarray(pin.getFrameJacobian(model, data, tip, pin.LOCAL))
    return int(np.linalg.matrix_rank(jacobian, tol=1e-9))
