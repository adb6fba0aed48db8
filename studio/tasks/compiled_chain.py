"""A square VKC's tick as one numba call (:func:`studio.tasks.chain_kernel.correct_and_invert`)
that gives the bits of its pinocchio path.

:class:`CompiledChain` holds a chain as the kernel's array and the tick's outputs:
``geometry`` (n + 1, 4, 4), joint i's ``T_before`` as ``[R | p]`` in ``geometry[i, :3]``,
its unit axis in ``geometry[i, 3, :3]`` and its kind in ``geometry[i, 3, 3]`` (the kernel's
code of the pinocchio joint the chain model has there), ``T_tip`` in the last slice. It
covers the chains of 6 virtual joints (square ``Jf``), each a revolute or prismatic joint
about an axis of its frame (``x`` … ``-z``); a VKC keeps its pinocchio path for any other.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from studio.spatial import FloatArray
from studio.tasks import chain_kernel, numpy_blas
from studio.tasks.chain_definition import AXES, ChainDefinition, VirtualJoint

__all__ = ["CompiledChain", "joint_code", "warm_up"]

#: the kernel's code of each pinocchio joint model a chain model may have
#: (:meth:`VirtualJoint.pinocchio_joint` decides which one a virtual joint is)
_CODES = {
    "JointModelRX": chain_kernel.REVOLUTE_X,
    "JointModelRY": chain_kernel.REVOLUTE_Y,
    "JointModelRZ": chain_kernel.REVOLUTE_Z,
    "JointModelPX": chain_kernel.PRISMATIC_X,
    "JointModelPY": chain_kernel.PRISMATIC_Y,
    "JointModelPZ": chain_kernel.PRISMATIC_Z,
    "JointModelRevoluteUnaligned": chain_kernel.REVOLUTE_UNALIGNED,
    "JointModelPrismaticUnaligned": chain_kernel.PRISMATIC_UNALIGNED,
}


def joint_code(joint: VirtualJoint) -> int | None:
    """The kernel's code for a virtual joint: that of the pinocchio joint model the chain
    model has for it (None: a joint the kernel does not know)."""
    return _CODES.get(str(joint.pinocchio_joint().shortname()))


def pose_array(T: pin.SE3) -> FloatArray:
    """``[R | p]`` (3 × 4) of a pose."""
    return np.asarray(T.homogeneous[:3, :], dtype=float).copy()


class CompiledChain:
    """A chain's array for the kernel and the results of its last :meth:`correct`.

    Args:
        chain: the chain's structure (any number of joints; :meth:`covers` says whether a
            VKC's tick may take the kernel).

    After :meth:`correct` returned True: ``Jf`` (6 × n), ``Ad_o2_world`` (6 × 6,
    ``Ad(T_world_o2⁻¹)``), ``T_o1_o2`` (3 × 4, ``[R | p]``), ``iterations``, ``residual``
    and ``rcond``; the arrays are views of one buffer, written in place by each call.
    """

    def __init__(self, chain: ChainDefinition) -> None:
        n = len(chain.joints)
        self.geometry = np.zeros((n + 1, 4, 4))
        for i, joint in enumerate(chain.joints):
            self.geometry[i, :3, :] = pose_array(joint.T_before)
            self.geometry[i, 3, :3] = AXES[joint.axis]
            code = joint_code(joint)
            if code is None:
                raise ValueError(f"chain {chain.name!r}: the kernel has no joint like "
                                 f"{joint.name!r} ({joint.kind} along {joint.axis})")
            self.geometry[i, 3, 3] = code
        self.geometry[n, :3, :] = pose_array(chain.T_tip)
        self.n = n
        self.outputs = np.zeros(6 * n + 36 + 12)
        self.Jf, self.Ad_o2_world, self.T_o1_o2 = self._views()
        self.iterations = 0
        self.residual = 0.0
        self.rcond = 1.0
        #: calls of :meth:`correct` that completed (the tick took the kernel)
        self.ticks = 0

    def _views(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``Jf``, ``Ad_o2_world`` and ``T_o1_o2``: views of the kernel's output buffer."""
        n = self.n
        outputs = self.outputs
        return (outputs[:6 * n].reshape(6, n), outputs[6 * n:6 * n + 36].reshape(6, 6),
                outputs[6 * n + 36:].reshape(3, 4))

    def __setstate__(self, state: dict[str, object]) -> None:
        """Unpickled: the views made again (pickle copies a view apart from its buffer)."""
        self.__dict__.update(state)
        self.Jf, self.Ad_o2_world, self.T_o1_o2 = self._views()

    @staticmethod
    def covers(chain: ChainDefinition) -> bool:
        """Whether a VKC of ``chain`` takes the kernel: 6 virtual joints (square ``Jf``), each
        of a kind the kernel knows, and NumPy's ``ddot`` found
        (:data:`studio.tasks.numpy_blas.AVAILABLE`)."""
        return (len(chain.joints) == 6 and numpy_blas.AVAILABLE
                and all(joint_code(joint) is not None for joint in chain.joints))

    def correct(self, T_world_o1: pin.SE3, T_world_o2: pin.SE3, chi: FloatArray,
                chi_velocity: FloatArray, dt: float, tolerance: float, max_iterations: int,
                Jf_inv_columns: FloatArray) -> bool:
        """Prediction and Newton correction of ``chi`` (in place), ``Jf``, ``Jf⁻¹`` (into
        ``Jf_inv_columns``, the ``.T`` of a Fortran-ordered n × 6 buffer) and
        ``Ad(T_world_o2⁻¹)`` in one call (:func:`studio.tasks.chain_kernel.correct_and_invert`);
        False if a Newton step met an exactly singular ``Jf`` (``chi`` is then unchanged:
        the caller takes its damped path from the same prediction)."""
        status, iterations, residual, rcond = chain_kernel.correct_and_invert(
            self.geometry, T_world_o1.homogeneous, T_world_o2.homogeneous, chi, chi_velocity,
            float(dt), float(tolerance), int(max_iterations), self.outputs, Jf_inv_columns)
        if status != chain_kernel.DONE:
            return False
        self.iterations = iterations
        self.residual = residual
        self.rcond = rcond
        self.ticks += 1
        return True

    def relative_pose(self) -> pin.SE3:
        """``T_o1_o2`` of the last :meth:`correct` as a pinocchio pose (a copy)."""
        return pin.SE3(self.T_o1_o2[:, :3].copy(), self.T_o1_o2[:, 3].copy())


_warm = False


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernel for the tick's argument types, once
    per process, when a VKC is made (never in a tick): a cartesian chain ticked once."""
    global _warm
    if _warm or not numpy_blas.AVAILABLE:
        return
    identity = pin.SE3.Identity()
    joints = tuple(VirtualJoint(f"{kind}{axis}", kind, axis)
                   for kind in ("translation", "rotation") for axis in "xyz")
    chain = CompiledChain(ChainDefinition("warm_up", joints))
    buffer = np.zeros((6, 6), order="F")
    chain.correct(identity, identity, np.zeros(6), np.zeros(6), 1e-3, 1e-10, 10, buffer.T)
    _warm = True
