"""Virtual kinematic chains (VKCs): the feature coordinates ``χf`` between two object frames.

A VKC is an ordered list of 1-DOF virtual joints from object frame ``o1`` to object frame
``o2``; the joint values are the feature coordinates ``χf``. The chain is held as a small
pinocchio model whose "world" is ``o1``, so its pose ``T_o1_o2(χf)`` and its Jacobian come
from pinocchio; a square chain's tick runs the same operations in one numba call
(:mod:`studio.tasks.compiled_chain`, bit for bit the pinocchio path's results).

Conventions (all exact, all tested against finite differences):

* ``Jf`` (6 × nf) is the chain Jacobian in the *tip* (o2) frame, pinocchio ``LOCAL``:
  ``T(χf + δχ) ≈ T(χf) · exp(Jf δχ)``.
* ``J_rel`` (6 × n) maps the stacked robot joint velocities ``q̇`` to the body twist of o2
  relative to o1, expressed in o2: ``J_rel = Ad(T_o2_world) (J_world_o2 − J_world_o1)``
  with pinocchio ``WORLD`` Jacobians. In the notes' notation ``J_rel = −Jq``, the second
  robot's Jacobian entering with the opposite sign of the first.
* Loop closure ``T(χf) = T_o1_o2(q)`` differentiated gives ``Jf χ̇f = J_rel q̇``, hence the
  prediction ``χ̇f = Jf⁻¹ J_rel q̇`` (= ``−Jf⁻¹ Jq q̇`` of the notes), and
  ``H = Jf⁻¹ J_rel`` (nf × n) is what the scene needs for ``A = Cq + Cf H``.
* Uncertainty coordinates ``χu`` (objects whose pose is estimated, docs/estimation.md):
  with ``Ju_o1``, ``Ju_o2`` the world Jacobians of the frames w.r.t. ``χu`` (6 × nu),
  ``J_rel_u = Ad(T_o2_world)(Ju_o2 − Ju_o1)`` and ``Hu = Jf⁻¹ J_rel_u``, the prediction
  is ``χ̇f = H q̇ + Hu χ̇u``; a CC's rows then have ``B = Cf Hu`` and ask
  ``A q̇ = ẏ°d − B χ̂̇u`` (the notes' ``Ju`` is ``−J_rel_u``).
* Correction: Newton iterations ``χf ← χf + Jf⁻¹ log6(T(χf)⁻¹ T_o1_o2)``, warm-started
  from the prediction, until the pose error norm ``‖log6(T(χf)⁻¹ T_o1_o2)‖`` is below the
  tolerance (default 1e-10).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dgesv

from studio.scene.frames import ObjectFrame
from studio.spatial import FloatArray
from studio.tasks import compiled_chain, lapack_kernels
from studio.tasks.chain_definition import (
    AXES,
    ChainDefinition,
    InitialGuess,
    JointKind,
    VirtualJoint,
)
from studio.tasks.compiled_chain import CompiledChain

__all__ = ["AXES", "ChainDefinition", "InitialGuess", "JointKind", "LoopClosureError",
           "VirtualJoint", "VirtualKinematicChain"]


class LoopClosureError(RuntimeError):
    """The loop of a VKC could not be closed from its initial guess."""


class VirtualKinematicChain:
    """A VKC between object frames ``o1`` and ``o2`` with prediction and loop closure.

    After :meth:`update` the chain holds (see the module docstring for the conventions):
    ``feature_coordinates`` (χf), ``Jf``, ``Jf_inv``, ``J_rel``, ``H = Jf⁻¹ J_rel``,
    ``residual`` (pose error norm after correction), ``iterations`` (Newton iterations of
    the last correction), ``rcond`` (a cheap conditioning estimate of ``Jf``) and
    ``near_singular``.

    Args:
        name: the VKC's name (``VKC_TraceLine``).
        o1, o2: the object frames the chain runs between.
        chain: the chain's structure.
        n_joints: number of stacked robot joints of the scene.
        tolerance: pose error norm at which the correction stops.
        max_iterations: Newton iterations per tick at most.
        singular_rcond: ``rcond`` below which the chain counts as near a singularity; ``Jf⁻¹``
            is then damped so that the engine keeps running.
        initial: initial feature coordinates (otherwise the chain's guess, or zeros).
        compiled: whether the tick may take the compiled chain (the same bits; False: the
            pinocchio path always, e.g. to compare the two).
    """

    def __init__(
        self,
        name: str,
        o1: ObjectFrame,
        o2: ObjectFrame,
        chain: ChainDefinition,
        n_joints: int,
        *,
        tolerance: float = 1e-10,
        max_iterations: int = 10,
        singular_rcond: float = 1e-6,
        initial: Sequence[float] | None = None,
        compiled: bool = True,
    ) -> None:
        self.name = name
        self.o1 = o1
        self.o2 = o2
        self.chain = chain
        self.tolerance = tolerance
        self.max_iterations = max_iterations
        self.singular_rcond = singular_rcond
        self.feature_names = chain.feature_names
        self.n_features = len(chain.joints)
        self.angular = chain.angular
        self._model, self._tip = chain.build_model()
        self._data = self._model.createData()
        self._eye6 = np.eye(6)
        #: μ² I of the damped least-squares inverse used near chain singularities (μ = 1e-3)
        self._singular_damping = 1e-6 * np.eye(self.n_features)
        self.feature_coordinates: FloatArray = (
            np.zeros(self.n_features) if initial is None else np.array(initial, dtype=float)
        )
        if self.feature_coordinates.shape != (self.n_features,):
            raise ValueError(
                f"VKC {name!r}: initial feature coordinates need {self.n_features} values "
                f"({', '.join(self.feature_names)})"
            )
        self._initial_given = initial is not None
        # the tick's LAPACK buffers: a Newton step, and Jf⁻¹ in dgesv's (Fortran) layout
        self._step = np.zeros(self.n_features)
        self._Jf_inv_buffer = lapack_kernels.fortran_buffer(self.n_features, 6)
        self._Jf_inv_columns = self._Jf_inv_buffer.T  # the view the kernel writes into
        lapack_kernels.warm_up()
        #: the tick in one numba call, the pinocchio path's bits (None: that path)
        self._compiled = (CompiledChain(chain)
                          if compiled and CompiledChain.covers(chain) else None)
        if self._compiled is not None:
            compiled_chain.warm_up()
        self.feature_velocities: FloatArray = np.zeros(self.n_features)
        self.Jf: FloatArray = np.zeros((6, self.n_features))
        self.Jf_inv: FloatArray = np.zeros((self.n_features, 6))
        self.J_rel: FloatArray = np.zeros((6, n_joints))
        self._zero_twist: FloatArray = np.zeros((6, n_joints))
        self._twist: FloatArray = np.zeros((6, n_joints))  # J_o2 − J_o1, written each tick
        self.H: FloatArray = np.zeros((self.n_features, n_joints))
        #: world Jacobians of o1, o2 w.r.t. the uncertainty coordinates (None: none)
        self.Ju_o1: FloatArray | None = None
        self.Ju_o2: FloatArray | None = None
        #: ``J_rel_u`` (6 × nu) and ``Hu = Jf⁻¹ J_rel_u`` (nf × nu), if uncertain
        self.J_rel_u: FloatArray | None = None
        self.Hu: FloatArray | None = None
        self._T_o1_o2: pin.SE3 | None = pin.SE3.Identity()
        self.residual = 0.0
        self.iterations = 0
        self.rcond = 1.0
        self.near_singular = False
        self.initialized = False

    def __setstate__(self, state: dict[str, object]) -> None:
        """Unpickled (perhaps in another process): its kernels load there now, not in a tick,
        and ``Jf⁻¹``'s kernel view is made again (pickle copies a view apart from its buffer)."""
        self.__dict__.update(state)
        self._Jf_inv_columns = self._Jf_inv_buffer.T
        lapack_kernels.warm_up()
        if self._compiled is not None:
            compiled_chain.warm_up()

    # ------------------------------------------------------------------------ chain model
    def pose(self, chi: FloatArray) -> pin.SE3:
        """``T_o1_o2`` of the chain at feature coordinates ``chi``."""
        pin.forwardKinematics(self._model, self._data, chi)
        return pin.updateFramePlacement(self._model, self._data, self._tip).copy()

    def jacobian(self, chi: FloatArray) -> FloatArray:
        """``Jf`` (6 × nf) at ``chi``, in the tip (o2) frame."""
        pin.computeJointJacobians(self._model, self._data, chi)
        pin.updateFramePlacement(self._model, self._data, self._tip)
        return np.asarray(pin.getFrameJacobian(self._model, self._data, self._tip, pin.LOCAL))

    def closure_error(self, chi: FloatArray, T_o1_o2: pin.SE3) -> FloatArray:
        """Body twist ``log6(T(χf)⁻¹ T_o1_o2)`` (6,) that separates the chain from the loop."""
        pin.forwardKinematics(self._model, self._data, chi)
        T_chain = pin.updateFramePlacement(self._model, self._data, self._tip)
        return np.asarray(pin.log6(T_chain.actInv(T_o1_o2)).vector)

    def joint_poses(self, chi: FloatArray) -> list[pin.SE3]:
        """``T_o1_joint`` of every virtual joint at ``chi`` (in chain order), then ``T_o1_o2``.

        Read-only and safe from any thread: it evaluates the chain's (immutable) model with
        a data object of its own, never the working data of :meth:`update`. At the feature
        coordinates of a closed loop the last pose is ``T_world_o1⁻¹ T_world_o2`` (to the
        loop-closure residual).
        """
        data = self._model.createData()
        pin.forwardKinematics(self._model, data, np.asarray(chi, dtype=float))
        joints = [data.oMi[index].copy() for index in range(1, self._model.njoints)]
        return [*joints, pin.updateFramePlacement(self._model, data, self._tip).copy()]

    # ------------------------------------------------------------------------ control tick
    @property
    def T_o1_o2(self) -> pin.SE3:
        """``T_world_o1⁻¹ T_world_o2`` the last update closed the loop onto (a new pose from
        the compiled tick's array after that tick)."""
        if self._T_o1_o2 is None and self._compiled is not None:
            self._T_o1_o2 = self._compiled.relative_pose()
        assert self._T_o1_o2 is not None
        return self._T_o1_o2

    @property
    def compiled(self) -> CompiledChain | None:
        """The compiled chain the tick takes (:mod:`studio.tasks.compiled_chain`), if any."""
        return self._compiled

    def relative_pose(self) -> pin.SE3:
        """``T_o1_o2 = T_world_o1⁻¹ T_world_o2`` from the object frames' current poses."""
        return self.o1.T_world_frame.actInv(self.o2.T_world_frame)

    def initialize(self) -> None:
        """Close the loop from scratch (first tick, or after the scene changed).

        Uses the chain's closed-form guess (or the given initial values, or zeros) and
        Levenberg–Marquardt iterations with the Jacobian recomputed each step.

        Raises:
            LoopClosureError: the loop does not close (residual stays above 1e-8).
        """
        T_target = self.relative_pose()
        if self.chain.initial_guess is not None and not self._initial_given:
            self.feature_coordinates = np.asarray(
                self.chain.initial_guess(T_target), dtype=float
            ).copy()
        chi = self.feature_coordinates.copy()
        damping = 1e-3
        error = self.closure_error(chi, T_target)
        norm = float(np.linalg.norm(error))
        for _ in range(200):
            if norm < 1e-3 * self.tolerance or damping >= 1e6:
                break
            J = self.jacobian(chi)
            step = np.linalg.solve(J.T @ J + damping * np.eye(self.n_features), J.T @ error)
            largest = float(np.max(np.abs(step)))
            if largest > 0.5:
                step *= 0.5 / largest
            candidate = chi + step
            candidate_error = self.closure_error(candidate, T_target)
            candidate_norm = float(np.linalg.norm(candidate_error))
            if candidate_norm < norm:
                chi, error, norm = candidate, candidate_error, candidate_norm
                damping = max(damping * 0.3, 1e-12)
            else:
                damping = min(damping * 10.0, 1e6)
        if norm > 1e-8:
            raise LoopClosureError(
                f"VKC {self.name!r} ({self.chain.name}): the loop between {self.o1.name!r} and "
                f"{self.o2.name!r} does not close (pose error {norm:.3g}); give initial "
                f"feature coordinates ({', '.join(self.feature_names)}) near the solution"
            )
        self.feature_coordinates = chi
        self.feature_velocities[:] = 0.0
        self._T_o1_o2 = T_target
        self._refresh_jacobians()
        self.residual = norm
        self.iterations = 0
        self.initialized = True

    def update(self, dt: float) -> None:
        """Prediction and correction of ``χf`` for this tick, then ``Jf``, ``J_rel``, ``H``.

        Prediction integrates the feature velocities ``χ̇f = H q̇`` of the previous tick
        (set by :meth:`set_joint_velocities`); correction runs Newton iterations
        ``χf ← χf + Jf(χf)⁻¹ log6(T(χf)⁻¹ T_o1_o2)`` from that prediction (already within
        O(dt²) of the solution, so one iteration is the rule). Each iteration evaluates the
        chain and its Jacobian in one pinocchio pass; the last one's Jacobian is reused.
        A square chain away from singularities does all of it, with ``Jf⁻¹`` and
        ``Ad(T_world_o2⁻¹)``, in one compiled call of the same bits
        (:mod:`studio.tasks.compiled_chain`; ``χf`` is then updated in place).
        """
        if not self.initialized:
            self.initialize()
            return
        compiled = self._compiled
        if compiled is not None and not self.near_singular and compiled.correct(
                self.o1.T_world_frame, self.o2.T_world_frame, self.feature_coordinates,
                self.feature_velocities, dt, self.tolerance, self.max_iterations,
                self._Jf_inv_columns):
            self._T_o1_o2 = None  # made from compiled.T_o1_o2 when asked for
            self.iterations = compiled.iterations
            self.residual = compiled.residual
            self._refresh_jacobians(compiled.Jf, compiled.rcond, compiled.Ad_o2_world)
            return
        model, data, tip = self._model, self._data, self._tip
        T_target = self.o1.T_world_frame.actInv(self.o2.T_world_frame)
        self._T_o1_o2 = T_target
        chi = self.feature_coordinates + dt * self.feature_velocities
        iterations = 0
        square = self.n_features == 6
        while True:
            pin.computeJointJacobians(model, data, chi)
            T_chain = pin.updateFramePlacement(model, data, tip)
            error = pin.log6(T_chain.actInv(T_target)).vector
            norm = math.sqrt(error.dot(error))  # (= error @ error: the same ddot, cheaper)
            if norm < self.tolerance or iterations >= self.max_iterations:
                break
            J = pin.getFrameJacobian(model, data, tip, pin.LOCAL)
            info = 1
            step = self._step
            if square and not self.near_singular:
                info = lapack_kernels.solve_vector(J, error, step)  # = dgesv(J, error)
            if info != 0:
                # near a singularity, or a redundant chain: damped least-squares step, so
                # that feature coordinates do not jump where Jf loses rank
                step = np.linalg.solve(J.T @ J + self._singular_damping, J.T @ error)
            chi = chi + step
            iterations += 1
        self.feature_coordinates = chi
        self.iterations = iterations
        self.residual = norm
        self._refresh_jacobians(pin.getFrameJacobian(model, data, tip, pin.LOCAL))

    def set_uncertainty(self, Ju_o1: FloatArray | None, Ju_o2: FloatArray | None) -> None:
        """Declare that o1 and/or o2 move with the uncertainty coordinates ``χu``: their
        (constant) world Jacobians w.r.t. ``χu`` (6 × nu), None for a frame that does not.
        """
        if Ju_o1 is None and Ju_o2 is None:
            self.Ju_o1 = self.Ju_o2 = self.J_rel_u = self.Hu = None
            return
        nu = (Ju_o1 if Ju_o1 is not None else Ju_o2).shape[1]  # type: ignore[union-attr]
        zero = np.zeros((6, nu))
        self.Ju_o1 = zero if Ju_o1 is None else np.array(Ju_o1, dtype=float)
        self.Ju_o2 = zero if Ju_o2 is None else np.array(Ju_o2, dtype=float)
        self.J_rel_u = np.zeros((6, nu))
        self.Hu = np.zeros((self.n_features, nu))
        if self.initialized:
            self._refresh_jacobians(self.Jf)

    def share_uncertainty(self, Ju_o1: FloatArray | None, Ju_o2: FloatArray | None) -> None:
        """:meth:`set_uncertainty` keeping the given arrays themselves (not copies): the
        uncertain bodies update them in place (a yaw's column moves with the estimate)."""
        self.set_uncertainty(Ju_o1, Ju_o2)
        if Ju_o1 is not None:
            self.Ju_o1 = Ju_o1
        if Ju_o2 is not None:
            self.Ju_o2 = Ju_o2

    def resize_joints(self, n_joints: int) -> None:
        """The scene's stacked joints changed (a robot came or went): the joint-sized
        arrays get ``n_joints`` columns (zero until the next tick's update); ``χf`` and
        the loop stay."""
        self.J_rel = np.zeros((6, n_joints))
        self._zero_twist = np.zeros((6, n_joints))
        self._twist = np.zeros((6, n_joints))
        self.H = np.zeros((self.n_features, n_joints))

    def set_joint_velocities(self, qdot: FloatArray) -> None:
        """Store the applied ``q̇`` as feature velocities ``χ̇f = H q̇`` for the next prediction
        (into the same array, no allocation)."""
        self.H.dot(qdot, out=self.feature_velocities)

    def _twist_buffer(self, shape: tuple[int, ...]) -> FloatArray:
        """The (6 × n) buffer of ``J_o2 − J_o1``, remade if the joints changed."""
        if self._twist.shape != shape:
            self._twist = np.zeros(shape)
        return self._twist

    def _refresh_jacobians(self, Jf: FloatArray | None = None, rcond: float | None = None,
                           Ad_o2_world: FloatArray | None = None) -> None:
        """``Jf`` (given, or computed at ``χf``), ``Jf⁻¹``, ``J_rel`` and ``H = Jf⁻¹ J_rel``
        (given ``rcond``: ``Jf⁻¹`` is in its buffer already, as is ``Ad(T_world_o2⁻¹)``)."""
        if Jf is None:
            Jf = self.jacobian(self.feature_coordinates)
        self.Jf = Jf
        if self.n_features == 6:
            # = dgesv(Jf, I) and the pivot ratio of its LU, in one compiled call
            Jf_inv = self._Jf_inv_buffer
            self.rcond = (lapack_kernels.invert(Jf, self._Jf_inv_columns) if rcond is None
                          else rcond)
        else:  # redundant chain: minimum-norm right inverse Jfᵀ (Jf Jfᵀ)⁻¹
            lu, _piv, inner_inv, info = dgesv(Jf @ Jf.T, self._eye6)
            Jf_inv = Jf.T @ inner_inv
            pivots = list(map(abs, lu.diagonal().tolist()))
            largest = max(pivots)
            self.rcond = min(pivots) / largest if info == 0 and largest > 0 else 0.0
        if self.rcond < self.singular_rcond:
            # near a chain singularity: damped least squares keeps Jf⁻¹ bounded
            self.near_singular = True
            Jf_inv = np.asarray(
                np.linalg.solve(Jf.T @ Jf + self._singular_damping, Jf.T), dtype=float)
        else:
            self.near_singular = False
        self.Jf_inv = Jf_inv
        o1, o2 = self.o1, self.o2
        o1_moves, o2_moves = o1.on_robot, o2.on_robot
        if o2_moves and o1_moves:
            J_twist = self._twist_buffer(o2.J_world_frame.shape)
            np.subtract(o2.J_world_frame, o1.J_world_frame, out=J_twist)
        elif o2_moves:
            J_twist = o2.J_world_frame
        elif o1_moves:
            J_twist = self._twist_buffer(o1.J_world_frame.shape)
            np.negative(o1.J_world_frame, out=J_twist)
        else:
            J_twist = self._zero_twist
        if self.J_rel.shape != J_twist.shape:  # the joints changed since the buffers were made
            self.J_rel = np.zeros(J_twist.shape)
            self.H = np.zeros((self.n_features, J_twist.shape[1]))
        if Ad_o2_world is None:
            Ad_o2_world = o2.T_world_frame.toActionMatrixInverse()
        # J_rel and H are written in place (ndarray.dot with out=: no allocation per tick)
        Ad_o2_world.dot(J_twist, out=self.J_rel)
        Jf_inv.dot(self.J_rel, out=self.H)
        if self.Ju_o2 is not None and self.Ju_o1 is not None:
            self.J_rel_u = Ad_o2_world @ (self.Ju_o2 - self.Ju_o1)
            self.Hu = Jf_inv @ self.J_rel_u
