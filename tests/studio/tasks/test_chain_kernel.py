"""The compiled VKC tick (:mod:`studio.tasks.chain_kernel`, :mod:`studio.tasks.compiled_chain`)
against pinocchio, bit for bit: every comparison is of the entries' bits (:func:`same_bits`),
never a tolerance.

The tick must give the same bits as the pinocchio path (docs/architecture.md): one ULP in a
VKC's ``H`` moves a weighted-QP run by ~3e-5. So each piece of the kernel (joint placements,
joint poses, world and tip-frame Jacobian columns, ``actInv``, the action matrix, ``log3`` and
``log6`` in each of their branches, NumPy's ``ddot``) is compared with pinocchio's on random
inputs, and whole VKC updates of every library chain (and a user's chain with negative and
unaligned axes) with and without the kernel.
"""

from __future__ import annotations

import math
import pickle
from collections.abc import Callable

import numpy as np
import pinocchio as pin
import pytest

from studio.scene.frames import ObjectFrame
from studio.tasks import chain_kernel, numpy_blas
from studio.tasks.chain_definition import AXES, ChainDefinition, VirtualJoint
from studio.tasks.compiled_chain import CompiledChain, joint_code
from studio.tasks.library import CHAINS, spherical
from studio.tasks.vkc import VirtualKinematicChain

FloatArray = np.ndarray
PRECISION = chain_kernel.PRECISION_2
DT = 0.002
#: pinocchio's joint model of each kernel joint code (VirtualJoint.pinocchio_joint)
JOINT_MODELS = {
    chain_kernel.REVOLUTE_X: pin.JointModelRX, chain_kernel.REVOLUTE_Y: pin.JointModelRY,
    chain_kernel.REVOLUTE_Z: pin.JointModelRZ, chain_kernel.PRISMATIC_X: pin.JointModelPX,
    chain_kernel.PRISMATIC_Y: pin.JointModelPY, chain_kernel.PRISMATIC_Z: pin.JointModelPZ,
    chain_kernel.REVOLUTE_UNALIGNED: pin.JointModelRevoluteUnaligned,
    chain_kernel.PRISMATIC_UNALIGNED: pin.JointModelPrismaticUnaligned,
}


def same_bits(a: object, b: object) -> bool:
    """Equal shapes and equal bits in every entry (stricter than ``np.array_equal``: the
    signs of zeros and the payloads of NaNs count too)."""
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return x.shape == y.shape and np.array_equal(x.view(np.int64), y.view(np.int64))


def pose_array(T: pin.SE3) -> FloatArray:
    return np.hstack([T.rotation, T.translation[:, None]])


def random_pose(rng: np.random.Generator) -> pin.SE3:
    """Random rotations, translations from 1e-3 to 10; some exact identities and zeros."""
    T = pin.SE3.Random()
    T.translation = rng.standard_normal(3) * 10 ** rng.uniform(-3, 1)
    if rng.random() < 0.2:
        T.rotation = np.eye(3)
    if rng.random() < 0.2:
        T.translation = np.zeros(3)
    return T


def test_compose_act_inverse_and_action_matrix_are_pinocchios() -> None:
    rng = np.random.default_rng(1)
    out, ad = np.empty((3, 4)), np.empty((6, 6))
    for _ in range(10_000):
        A, B = random_pose(rng), random_pose(rng)
        chain_kernel.compose(pose_array(A), pose_array(B), out)
        assert same_bits(out, pose_array(A * B))
        chain_kernel.act_inverse(pose_array(A), pose_array(B), out)
        assert same_bits(out, pose_array(A.actInv(B)))
        chain_kernel.action_matrix_inverse(pose_array(A), ad)
        assert same_bits(ad, A.toActionMatrixInverse())


# ------------------------------------------------------------------------------ log3, log6
def branch(R: FloatArray) -> str:
    """Which branch of pinocchio's log3/log6 a rotation takes."""
    Rn = chain_kernel.renormalized(np.ascontiguousarray(R))
    trace = Rn[0, 0] + (Rn[1, 1] + Rn[2, 2])
    if (trace - 1.0) / 2.0 < -1.0 + PRECISION:
        return "near_pi"
    if trace > 3.0 - PRECISION:
        theta = math.sqrt(2.0 * (1.0 - (trace - 1.0) / 2.0) + chain_kernel.EPS**2)
        return "tiny" if theta < PRECISION else "small"
    return "generic"


#: angle samplers of each branch: generic, small (trace ≥ 3 − ε^⅓: log6's series), tiny
#: (θ < ε^⅓: log3's series too), near π (the axis from the largest diagonal entry)
ANGLES: dict[str, Callable[[np.random.Generator], float]] = {
    "generic": lambda rng: rng.uniform(0.01, math.pi - 0.01),
    "small": lambda rng: 10 ** rng.uniform(-5.0, -2.7),
    "tiny": lambda rng: 0.0 if rng.random() < 0.2 else 10 ** rng.uniform(-14.0, -6.0),
    "near_pi": lambda rng: math.pi - (0.0 if rng.random() < 0.1 else 10 ** rng.uniform(-9, -2.7)),
}


@pytest.mark.parametrize("expected", list(ANGLES))
def test_log3_and_log6_are_pinocchios_in_each_branch(expected: str) -> None:
    rng = np.random.default_rng(list(ANGLES).index(expected))
    out, w = np.empty(6), np.empty(3)
    hits = 0
    samples = 5_000
    for _ in range(samples):
        axis = rng.standard_normal(3)
        if rng.random() < 0.3:  # axes along ±x, ±y, ±z: each diagonal entry the largest
            axis = np.eye(3)[rng.integers(3)] * rng.choice([-1.0, 1.0])
        R = pin.exp3(axis / np.linalg.norm(axis) * ANGLES[expected](rng))
        if rng.random() < 0.5:  # a product of rotations: not exactly orthonormal
            small = rng.standard_normal(3) * 1e-4
            R = R @ pin.exp3(small) @ pin.exp3(-small * (1 + 1e-3))
        p = np.zeros(3) if rng.random() < 0.2 else rng.standard_normal(3) * 10 ** rng.uniform(-6, 1)
        T = pin.SE3(R, p)
        hits += branch(R) == expected
        chain_kernel.log6(pose_array(T), out)
        assert same_bits(out, pin.log6(T).vector), (expected, np.trace(R))
        chain_kernel.log3(np.ascontiguousarray(R), w)
        assert same_bits(w, pin.log3(R)), (expected, np.trace(R))
    assert hits > 0.8 * samples  # the samples do exercise the branch


# --------------------------------------------------------------------------- random chains
def random_chain(rng: np.random.Generator, n: int) -> tuple[pin.Model, int, FloatArray, FloatArray]:
    """A pinocchio model of ``n`` random joints (every kind, every axis) and random fixed
    placements, its tip frame id, and the kernel's ``kinds`` and ``geometry``."""
    model = pin.Model()
    parent = 0
    kinds = np.empty(n, dtype=np.int64)
    geometry = np.zeros((n + 1, 4, 4))
    for i in range(n):
        kind = "rotation" if rng.random() < 0.5 else "translation"
        axis = list(AXES)[rng.integers(len(AXES))]
        joint = VirtualJoint(f"j{i}", kind, axis, T_before=random_pose(rng))  # type: ignore[arg-type]
        code = joint_code(joint)
        assert code is not None
        kinds[i] = code
        geometry[i, :3, :] = pose_array(joint.T_before)
        geometry[i, 3, :3] = AXES[axis]
        parent = model.addJoint(parent, joint.pinocchio_joint(), joint.T_before, joint.name)
    T_tip = random_pose(rng)
    geometry[n, :3, :] = pose_array(T_tip)
    tip = model.addFrame(pin.Frame("o2", parent, 0, T_tip, pin.OP_FRAME), False)
    return model, int(tip), kinds, geometry


def test_joint_codes_are_the_pinocchio_joints_of_the_chain_model() -> None:
    for kind in ("rotation", "translation"):
        for axis in AXES:
            joint = VirtualJoint("j", kind, axis)
            code = joint_code(joint)
            assert code is not None
            assert isinstance(joint.pinocchio_joint(), JOINT_MODELS[code])
            joints = tuple(VirtualJoint(f"j{k}", kind, axis) for k in range(6))
            assert np.all(CompiledChain(ChainDefinition("c", joints)).geometry[:6, 3, 3] == code)


def test_chain_pose_and_jacobians_are_pinocchios() -> None:
    rng = np.random.default_rng(7)
    local = np.empty((3, 4))
    for _ in range(500):
        n = int(rng.integers(1, 9))
        model, tip, kinds, geometry = random_chain(rng, n)
        data = model.createData()
        poses, J_world = np.empty((n, 3, 4)), np.empty((6, n))
        T_chain, Jf = np.empty((3, 4)), np.empty((6, n))
        for _config in range(4):
            chi = rng.standard_normal(n) * 10 ** rng.uniform(-8, 1, n)
            if rng.random() < 0.1:
                chi[:] = 0.0
            pin.computeJointJacobians(model, data, chi)
            T_frame = pin.updateFramePlacement(model, data, tip)
            J_local = np.asarray(pin.getFrameJacobian(model, data, tip, pin.LOCAL)).reshape(6, n)
            chain_kernel.chain_pose_and_jacobian(kinds, geometry, chi, poses, J_world, T_chain, Jf)
            for i in range(n):
                chain_kernel.joint_transform(kinds[i], geometry[i, 3, :3], chi[i],
                                             geometry[i, :3, :], local)
                assert same_bits(local, pose_array(data.liMi[i + 1])), kinds[i]
                assert same_bits(poses[i], pose_array(data.oMi[i + 1])), kinds[i]
            assert same_bits(J_world, np.asarray(data.J).reshape(6, n))
            assert same_bits(T_chain, pose_array(T_frame))
            assert same_bits(Jf, J_local)


def test_numpy_ddot_is_ndarray_dot() -> None:
    assert numpy_blas.AVAILABLE
    rng = np.random.default_rng(8)
    for _ in range(20_000):
        n = 6 if rng.random() < 0.7 else int(rng.integers(1, 40))
        x = rng.standard_normal(n) * 10 ** rng.uniform(-10, 3, n)
        y = x if rng.random() < 0.5 else rng.standard_normal(n)
        assert same_bits(numpy_blas.ddot(x, y), x.dot(y))


# ------------------------------------------------------------------------- whole VKC ticks
def user_chain() -> ChainDefinition:
    """6 joints with offsets, negative (unaligned) axes and a tip offset."""
    rng = np.random.default_rng(99)

    def offset() -> pin.SE3:
        return pin.exp6(pin.Motion(rng.uniform(-0.3, 0.3, 6)))

    return ChainDefinition("user", (
        VirtualJoint("a", "translation", "-x", T_before=offset()),
        VirtualJoint("b", "rotation", "-y", T_before=offset()),
        VirtualJoint("c", "translation", "-z"),
        VirtualJoint("d", "rotation", "x", T_before=offset()),
        VirtualJoint("e", "rotation", "-z"),
        VirtualJoint("f", "rotation", "-x", T_before=offset()),
    ), T_tip=offset())


CHAIN_CASES = {**{name: make for name, make in CHAINS.items()}, "user": user_chain}
N_JOINTS = 7
#: feature coordinates away from every chain's singularities (radius, distance, d > 0)
CHI = np.array([0.3, 0.35, 0.5, 0.2, -0.3, 0.4])


def twin_vkcs(chain: ChainDefinition, rng: np.random.Generator) -> list[VirtualKinematicChain]:
    """The same VKC twice, with and without the kernel, between frames on (pretend) robot
    joints at the same random poses and Jacobians (the loop closed near :data:`CHI`)."""
    T_world_o1 = pin.exp6(pin.Motion(rng.uniform(-1.0, 1.0, 6)))
    guess = CHI + rng.uniform(-1e-2, 1e-2, 6)
    J1, J2 = rng.standard_normal((6, N_JOINTS)), rng.standard_normal((6, N_JOINTS))
    vkcs = []
    for compiled in (True, False):
        o1 = ObjectFrame("o1", "A", "base", pin.SE3.Identity())
        o2 = ObjectFrame("o2", "B", "base", pin.SE3.Identity())
        for frame, J in ((o1, J1), (o2, J2)):
            frame.J_world_frame = J.copy()
            frame.pin_frame_id = 0
        vkc = VirtualKinematicChain("VKC", o1, o2, chain, N_JOINTS, compiled=compiled)
        o1.T_world_frame = T_world_o1.copy()
        o2.T_world_frame = T_world_o1 * vkc.pose(CHI)
        vkc.feature_coordinates = guess.copy()
        vkcs.append(vkc)
    assert vkcs[0].compiled is not None and vkcs[1].compiled is None
    return vkcs


def assert_same_state(a: VirtualKinematicChain, b: VirtualKinematicChain) -> None:
    for name in ("feature_coordinates", "Jf", "Jf_inv", "J_rel", "H"):
        assert same_bits(getattr(a, name), getattr(b, name)), name
    assert (a.residual, a.iterations, a.rcond, a.near_singular) == (
        b.residual, b.iterations, b.rcond, b.near_singular)
    assert same_bits(a.T_o1_o2.homogeneous, b.T_o1_o2.homogeneous)


@pytest.mark.parametrize("name", list(CHAIN_CASES))
def test_vkc_ticks_with_the_kernel_give_the_pinocchio_paths_bits(name: str) -> None:
    rng = np.random.default_rng(list(CHAIN_CASES).index(name))
    vkcs = twin_vkcs(CHAIN_CASES[name](), rng)
    for vkc in vkcs:
        vkc.initialize()
    ticks = 150
    for _ in range(ticks):
        qdot = rng.standard_normal(N_JOINTS) * 0.2
        moves = [pin.exp6(pin.Motion(rng.standard_normal(6) * 2e-3)) for _ in range(2)]
        for vkc in vkcs:
            vkc.set_joint_velocities(qdot)
            vkc.o1.T_world_frame = moves[0] * vkc.o1.T_world_frame
            vkc.o2.T_world_frame = moves[1] * vkc.o2.T_world_frame
            vkc.update(DT)
        assert_same_state(*vkcs)
    compiled = vkcs[0].compiled
    assert compiled is not None and compiled.ticks == ticks


def test_a_chain_through_a_singularity_keeps_the_bits() -> None:
    """The cartesian chain driven through gimbal lock (ry = π/2): damped ticks near it (the
    pinocchio path), the kernel on either side; every tick the same bits."""
    vkcs = twin_vkcs(CHAINS["cartesian"](), np.random.default_rng(11))
    chi = np.array([0.2, -0.1, 0.3, 0.4, 0.0, -0.3])
    half_pi = math.pi / 2
    sweep = np.concatenate([np.linspace(half_pi - 0.02, half_pi - 1e-5, 20),
                            np.linspace(half_pi - 2e-6, half_pi + 2e-6, 41),
                            np.linspace(half_pi + 1e-5, half_pi + 0.02, 20)])
    singular_ticks = 0
    for ry in sweep:
        chi[4] = ry
        for vkc in vkcs:
            vkc.o2.T_world_frame = vkc.o1.T_world_frame * vkc.pose(chi)
            vkc.update(DT)
        assert_same_state(*vkcs)
        singular_ticks += vkcs[0].near_singular
    compiled = vkcs[0].compiled
    assert compiled is not None
    assert singular_ticks > 5 and compiled.ticks > 20


def test_an_exactly_singular_newton_step_leaves_the_state_to_the_damped_path() -> None:
    """At polar = 0 the spherical chain's azimuth and rz columns are equal: LAPACK's
    ``dgesv`` meets a zero pivot, the kernel declines (χf unchanged) and the VKC takes its
    damped step, as the pinocchio path does."""
    chi = np.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
    vkcs = twin_vkcs(spherical(), np.random.default_rng(12))
    for vkc in vkcs:
        vkc.o1.T_world_frame = pin.SE3.Identity()
        vkc.o2.T_world_frame = vkc.pose(chi) * pin.exp6(pin.Motion(np.full(6, 1e-4)))
        vkc.feature_coordinates = chi.copy()
        vkc.initialized = True  # as after an earlier tick, away from the singularity
    compiled = vkcs[0].compiled
    assert compiled is not None
    before = chi.copy()
    assert not compiled.correct(vkcs[0].o1.T_world_frame, vkcs[0].o2.T_world_frame, before,
                                np.zeros(6), DT, 1e-10, 10, np.zeros((6, 6), order="F").T)
    assert same_bits(before, chi)
    for vkc in vkcs:
        vkc.update(DT)
    assert_same_state(*vkcs)
    assert compiled.ticks == 0


def test_redundant_chains_keep_the_pinocchio_path() -> None:
    joints = (*CHAINS["cartesian"]().joints, VirtualJoint("extra", "rotation", "z"))
    chain = ChainDefinition("redundant", joints)
    assert not CompiledChain.covers(chain)
    o1 = ObjectFrame("o1", "A", "base", pin.SE3.Identity())
    o2 = ObjectFrame("o2", "B", "base", pin.SE3.Identity())
    assert VirtualKinematicChain("VKC", o1, o2, chain, 0).compiled is None


def test_one_compilation_serves_every_chain() -> None:
    """The tick's argument types do not depend on the chain (nor on how the frames' poses
    were made), so the kernel compiled when the first VKC is made serves every later one:
    no compilation inside a tick."""
    rng = np.random.default_rng(13)
    for make in CHAIN_CASES.values():
        vkc = twin_vkcs(make(), rng)[0]
        vkc.initialize()
        vkc.o2.T_world_frame = vkc.o2.T_world_frame * pin.exp6(pin.Motion(np.full(6, 1e-3)))
        vkc.update(DT)
        vkc.update(np.float64(DT))
    assert len(chain_kernel.correct_and_invert.signatures) == 1


def test_a_pickled_vkc_ticks_the_same_bits() -> None:
    vkcs = twin_vkcs(CHAIN_CASES["laser_on_plane"](), np.random.default_rng(14))
    vkcs[0].initialize()
    vkcs[1] = pickle.loads(pickle.dumps(vkcs[0]))
    for _ in range(3):
        for vkc in vkcs:
            vkc.o2.T_world_frame = vkc.o2.T_world_frame * pin.exp6(pin.Motion(np.full(6, 1e-3)))
            vkc.update(DT)
        assert_same_state(*vkcs)
    assert [vkc.compiled.ticks for vkc in vkcs if vkc.compiled is not None] == [3, 3]
