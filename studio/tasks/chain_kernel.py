"""A VKC's tick as numba kernels that give pinocchio's bits exactly.

The functions here do the *same IEEE double operations, in the same order and association*
as pinocchio 4.1's compiled code does for the chain's pose, its Jacobian, ``SE3.actInv``,
``log6`` and the action matrix; they are checked entry by entry with ``np.array_equal``
against pinocchio (tests/studio/tasks/test_chain_kernel.py). That is what makes them usable
in the tick at all (docs/architecture.md, "The tick must give the same bits"): the installed
pinocchio is SSE2 code without fused multiply-add, whose packet operations are per-lane IEEE
operations, numba without ``fastmath`` contracts nothing, and both call glibc's ``sin``,
``cos``, ``acos``, ``atan2``. What differs from one expression to another is only how Eigen
sums three terms (found by reading pinocchio's sources, then by trying each association
against pinocchio on random inputs until every entry was equal):

* ``R x`` (a column-major 3 × 3 times a 3-vector or a matrix's column): rows 0 and 1 are a
  packet, accumulated column by column, ``(r₀x₀ + r₁x₁) + r₂x₂``; row 2 is a scalar
  reduction halved, ``r₀x₀ + (r₁x₁ + r₂x₂)`` (:func:`rotate_row`);
* ``Rᵀ x`` (a transposed, so row-major, lhs), a dot product and the squared norm of a
  3-vector or of a matrix's column: a packet reduction, ``(a₀b₀ + a₁b₁) + a₂b₂``
  (:func:`dot3`);
* a trace (a diagonal: no packets) ``d₀ + (d₁ + d₂)``;
* cross products are Eigen's ``(a₁b₂ − a₂b₁, a₂b₀ − a₀b₂, a₀b₁ − a₁b₀)``.

Where one of pinocchio's expressions has a zero term (a unit axis, a cross product with a
basis vector), the same zero is added here, so that even the signs of zeros agree.

Poses are held as (3 × 4) arrays ``[R | p]``. A chain is one array, ``geometry``
(n + 1, 4, 4): its slice ``[i, :3, :]`` is joint i's fixed ``T_before``, ``[i, 3, :3]`` its
unit axis and ``[i, 3, 3]`` its kind (:data:`REVOLUTE_X` … :data:`PRISMATIC_UNALIGNED`, as
a float); the last slice holds ``T_tip``. One compilation serves every chain.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

from studio.tasks import lapack_kernels, numpy_blas

#: joint kinds of :func:`chain_pose_and_jacobian`: aligned revolute and prismatic joints
#: (axis x, y, z of the joint frame), and pinocchio's unaligned ones (any unit axis)
REVOLUTE_X, REVOLUTE_Y, REVOLUTE_Z = 0, 1, 2
PRISMATIC_X, PRISMATIC_Y, PRISMATIC_Z = 3, 4, 5
REVOLUTE_UNALIGNED, PRISMATIC_UNALIGNED = 6, 7

EPS = float(np.finfo(float).eps)
#: pinocchio's ``TaylorSeriesExpansion<double>::precision<2>()`` = ε^(1/3)
PRECISION_2 = math.pow(EPS, 1.0 / 3.0)


@numba.njit(cache=True, inline="always")
def dot3(a0: float, a1: float, a2: float, b0: float, b1: float, b2: float) -> float:
    """``a·b`` summed as Eigen's packet reduction: ``(a₀b₀ + a₁b₁) + a₂b₂``."""
    return (a0 * b0 + a1 * b1) + a2 * b2


@numba.njit(cache=True, inline="always")
def rotate_row(R: Any, i: int, x0: float, x1: float, x2: float) -> Any:
    """Row ``i`` of ``R x`` as Eigen's lazy product sums it (rows 0, 1 a packet, row 2 a
    halved scalar reduction: see the module docstring)."""
    if i < 2:
        return (R[i, 0] * x0 + R[i, 1] * x1) + R[i, 2] * x2
    return R[i, 0] * x0 + (R[i, 1] * x1 + R[i, 2] * x2)


@numba.njit(cache=True)
def compose(A: Any, B: Any, out: Any) -> None:  # pragma: no cover - compiled
    """``out = A · B`` of (3 × 4) poses: ``[R_A R_B | p_A + R_A p_B]`` (pinocchio's
    ``SE3 * SE3``); ``out`` must not be ``A`` or ``B``."""
    for i in range(3):
        for j in range(3):
            out[i, j] = rotate_row(A, i, B[0, j], B[1, j], B[2, j])
        out[i, 3] = A[i, 3] + rotate_row(A, i, B[0, 3], B[1, 3], B[2, 3])


@numba.njit(cache=True)
def act_inverse(A: Any, B: Any, out: Any) -> None:  # pragma: no cover - compiled
    """``out = A⁻¹ · B`` of (3 × 4) poses: ``[R_Aᵀ R_B | R_Aᵀ (p_B − p_A)]`` (pinocchio's
    ``A.actInv(B)``)."""
    d0 = B[0, 3] - A[0, 3]
    d1 = B[1, 3] - A[1, 3]
    d2 = B[2, 3] - A[2, 3]
    for i in range(3):
        for j in range(3):
            out[i, j] = dot3(A[0, i], A[1, i], A[2, i], B[0, j], B[1, j], B[2, j])
        out[i, 3] = dot3(A[0, i], A[1, i], A[2, i], d0, d1, d2)


@numba.njit(cache=True)
def action_matrix_inverse(T: Any, out: Any) -> None:  # pragma: no cover - compiled
    """``out`` (6 × 6) = ``Ad(T⁻¹) = [Rᵀ  −Rᵀ[p]ₓ ; 0  Rᵀ]`` of a (3 × 4) pose ``T``
    (pinocchio's ``toActionMatrixInverse``: column k of the upper right block is
    ``Rᵀ (e_k × p)``)."""
    p0, p1, p2 = T[0, 3], T[1, 3], T[2, 3]
    for i in range(3):
        for j in range(3):
            out[i, j] = T[j, i]
            out[i + 3, j + 3] = T[j, i]
            out[i + 3, j] = 0.0
        out[i, 3] = dot3(T[0, i], T[1, i], T[2, i], 0.0, -p2, p1)
        out[i, 4] = dot3(T[0, i], T[1, i], T[2, i], p2, 0.0, -p0)
        out[i, 5] = dot3(T[0, i], T[1, i], T[2, i], -p1, p0, 0.0)


@numba.njit(cache=True)
def joint_transform(kind: int, axis: Any, q: float, T_before: Any,
                    out: Any) -> None:  # pragma: no cover - compiled
    """``out = T_before · M(q)`` (3 × 4), the joint's placement in its parent (pinocchio's
    ``liMi``): for an aligned revolute joint about axis ``a`` the rotation's column ``a``
    stays, the next one is ``cos q · r_{a+1} + sin q · r_{a+2}`` and the third their cross
    product (pinocchio's ``TransformRevolute`` action); an aligned prismatic joint adds
    ``q r_a`` to the translation; an unaligned revolute joint composes with Rodrigues'
    ``R(u, q) = cos q I + sin q [u]ₓ + (1 − cos q) u uᵀ``; an unaligned prismatic joint adds
    ``R (u q)``."""
    for i in range(3):
        for j in range(4):
            out[i, j] = T_before[i, j]
    if kind <= REVOLUTE_Z:
        s = math.sin(q)
        c = math.cos(q)
        a = kind
        b = (a + 1) % 3
        d = (a + 2) % 3
        for i in range(3):
            out[i, b] = c * T_before[i, b] + s * T_before[i, d]
        # column d = column a × column b (Eigen's cross)
        x0, x1, x2 = out[0, a], out[1, a], out[2, a]
        y0, y1, y2 = out[0, b], out[1, b], out[2, b]
        out[0, d] = x1 * y2 - x2 * y1
        out[1, d] = x2 * y0 - x0 * y2
        out[2, d] = x0 * y1 - x1 * y0
    elif kind <= PRISMATIC_Z:
        a = kind - PRISMATIC_X
        for i in range(3):
            out[i, 3] = T_before[i, 3] + T_before[i, a] * q
    elif kind == REVOLUTE_UNALIGNED:
        M = np.zeros((3, 4))
        rodrigues(axis, math.cos(q), math.sin(q), M)
        compose(T_before, M, out)
    else:
        u0, u1, u2 = axis[0] * q, axis[1] * q, axis[2] * q
        for i in range(3):
            out[i, 3] = T_before[i, 3] + rotate_row(T_before, i, u0, u1, u2)


@numba.njit(cache=True)
def rodrigues(u: Any, c: float, s: float, out: Any) -> None:  # pragma: no cover - compiled
    """The rotation ``cos θ I + sin θ [u]ₓ + (1 − cos θ) u uᵀ`` about the unit axis ``u``
    into ``out[:, :3]`` (pinocchio's ``toRotationMatrix``, term by term)."""
    sx, sy, sz = s * u[0], s * u[1], s * u[2]
    cx, cy = (1.0 - c) * u[0], (1.0 - c) * u[1]
    cz = (1.0 - c) * u[2]
    tmp = cx * u[1]
    out[0, 1] = tmp - sz
    out[1, 0] = tmp + sz
    tmp = cx * u[2]
    out[0, 2] = tmp + sy
    out[2, 0] = tmp - sy
    tmp = cy * u[2]
    out[1, 2] = tmp - sx
    out[2, 1] = tmp + sx
    out[0, 0] = cx * u[0] + c
    out[1, 1] = cy * u[1] + c
    out[2, 2] = cz * u[2] + c


@numba.njit(cache=True)
def joint_motion(kind: int, axis: Any, T: Any, J: Any, column: int) -> None:  # pragma: no cover
    """Column ``column`` of the chain's ``WORLD`` Jacobian: the joint's motion subspace moved
    by its world pose ``T`` (pinocchio's ``oMi.act(S)``): revolute ``[p × r ; r]`` with
    ``r`` the world axis, prismatic ``[r ; 0]``."""
    if kind <= REVOLUTE_Z or kind == REVOLUTE_UNALIGNED:
        if kind == REVOLUTE_UNALIGNED:
            r0 = rotate_row(T, 0, axis[0], axis[1], axis[2])
            r1 = rotate_row(T, 1, axis[0], axis[1], axis[2])
            r2 = rotate_row(T, 2, axis[0], axis[1], axis[2])
        else:
            r0, r1, r2 = T[0, kind], T[1, kind], T[2, kind]
        p0, p1, p2 = T[0, 3], T[1, 3], T[2, 3]
        J[0, column] = p1 * r2 - p2 * r1
        J[1, column] = p2 * r0 - p0 * r2
        J[2, column] = p0 * r1 - p1 * r0
        J[3, column] = r0
        J[4, column] = r1
        J[5, column] = r2
    else:
        if kind == PRISMATIC_UNALIGNED:
            for i in range(3):
                J[i, column] = rotate_row(T, i, axis[0], axis[1], axis[2])
        else:
            for i in range(3):
                J[i, column] = T[i, kind - PRISMATIC_X]
        for i in range(3, 6):
            J[i, column] = 0.0


@numba.njit(cache=True)
def chain_pose_and_jacobian(kinds: Any, geometry: Any, chi: Any, poses: Any, J_world: Any,
                            T_chain: Any, Jf: Any) -> None:  # pragma: no cover - compiled
    """The chain at ``chi``: ``T_chain`` = ``T(χf)`` (3 × 4) and ``Jf`` (6 × n), its
    Jacobian in the tip frame (pinocchio's ``computeJointJacobians``,
    ``updateFramePlacement`` and ``getFrameJacobian(LOCAL)``): joint poses
    ``T_o1_i = T_o1_{i−1} · T_before_i · M_i(χf_i)`` into ``poses`` (n × 3 × 4), world
    columns ``J_world[:, i]`` (6 × n), then ``T_chain = T_o1_{n−1} T_tip`` and each column
    moved into the tip frame, ``[Rᵀ (v − p × ω) ; Rᵀ ω]``."""
    n = kinds.shape[0]
    local = np.empty((3, 4))
    for i in range(n):
        kind = kinds[i]
        axis = geometry[i, 3, :3]
        if i == 0:
            joint_transform(kind, axis, chi[i], geometry[i, :3, :], poses[i])
        else:
            joint_transform(kind, axis, chi[i], geometry[i, :3, :], local)
            compose(poses[i - 1], local, poses[i])
        joint_motion(kind, axis, poses[i], J_world, i)
    compose(poses[n - 1], geometry[n, :3, :], T_chain)
    R = T_chain
    p0, p1, p2 = T_chain[0, 3], T_chain[1, 3], T_chain[2, 3]
    for j in range(n):
        w0, w1, w2 = J_world[3, j], J_world[4, j], J_world[5, j]
        v0 = J_world[0, j] - (p1 * w2 - p2 * w1)
        v1 = J_world[1, j] - (p2 * w0 - p0 * w2)
        v2 = J_world[2, j] - (p0 * w1 - p1 * w0)
        for i in range(3):
            Jf[i, j] = dot3(R[0, i], R[1, i], R[2, i], v0, v1, v2)
            Jf[i + 3, j] = dot3(R[0, i], R[1, i], R[2, i], w0, w1, w2)


@numba.njit(cache=True)
def renormalized(R: Any) -> Any:  # pragma: no cover - compiled
    """pinocchio's ``renormalize_rotation_matrix``: the first two columns of ``R`` divided
    by their norms, ``c₂ = c₀ × c₁``, then ``c₀ = c₁ × c₂`` (3 × 3)."""
    out = np.empty((3, 3))
    for j in range(2):
        a0, a1, a2 = R[0, j], R[1, j], R[2, j]
        norm = math.sqrt(dot3(a0, a1, a2, a0, a1, a2))
        out[0, j] = a0 / norm
        out[1, j] = a1 / norm
        out[2, j] = a2 / norm
    for target, first, second in ((2, 0, 1), (0, 1, 2)):
        x0, x1, x2 = out[0, first], out[1, first], out[2, first]
        y0, y1, y2 = out[0, second], out[1, second], out[2, second]
        out[0, target] = x1 * y2 - x2 * y1
        out[1, target] = x2 * y0 - x0 * y2
        out[2, target] = x0 * y1 - x1 * y0
    return out


@numba.njit(cache=True)
def theta_axis(i0: int, value: float, R: Any) -> Any:  # pragma: no cover - compiled
    """pinocchio's ``compute_theta_axis<i0>`` (the rotation angle near π from the diagonal
    entry ``i0``): ``s = ±√(value + ε + ε²)``, the axis ``(s/2, (R_{i1 i0} + R_{i0 i1})/(2s),
    (R_{i2 i0} + R_{i0 i2})/(2s))`` normalised and ``θ = 2 atan2(‖axis‖, w)`` with
    ``w = (R_{i2 i1} − R_{i1 i2})/(2s)``; returns ``(θ, axis₀, axis₁, axis₂)``."""
    i1 = (i0 + 1) % 3
    i2 = (i0 + 2) % 3
    sign = 1.0 if R[i2, i1] >= R[i1, i2] else -1.0
    s = math.sqrt(value + EPS + EPS * EPS) * sign
    axis = np.empty(3)
    axis[i0] = s / 2.0
    inverse = 1.0 / (2.0 * s)
    axis[i1] = inverse * (R[i1, i0] + R[i0, i1])
    axis[i2] = inverse * (R[i2, i0] + R[i0, i2])
    w = inverse * (R[i2, i1] - R[i1, i2])
    norm = math.sqrt(dot3(axis[0], axis[1], axis[2], axis[0], axis[1], axis[2]))
    angle = 2.0 * math.atan2(norm, w)
    return angle, axis[0] / norm, axis[1] / norm, axis[2] / norm


@numba.njit(cache=True)
def log3(R: Any, w: Any) -> Any:  # pragma: no cover - compiled
    """pinocchio's ``log3``: the rotation vector ``w`` (3,) of ``R`` and its angle ``θ`` in
    [0, π] (returned). ``R`` is renormalised; with ``tr`` its trace and ``cos θ = (tr − 1)/2``,
    ``θ = acos(cos θ)`` (``√(2(1 − cos θ) + ε²)`` when ``tr ≥ 3 − ε^⅓``, π minus that when
    ``tr ≤ −1 + ε^⅓``) and ``w = θ/sin θ · vee(R − Rᵀ)/2`` (a Taylor series below θ = ε^⅓);
    near π (``cos θ < −1 + ε^⅓``) the axis comes from the largest diagonal entry."""
    Rn = renormalized(R)
    tr = Rn[0, 0] + (Rn[1, 1] + Rn[2, 2])
    cos_value = (tr - 1.0) / 2.0
    if cos_value < -1.0 + PRECISION_2:
        values = np.empty(3)
        for k in range(3):
            values[k] = (2.0 * Rn[k, k] - tr) + 1.0
        if values[0] >= values[1]:
            k = 0 if values[0] >= values[2] else 2
        else:
            k = 1 if values[1] >= values[2] else 2
        theta, a0, a1, a2 = theta_axis(k, values[k], Rn)
        w[0] = theta * a0
        w[1] = theta * a1
        w[2] = theta * a2
        return theta
    if tr <= 3.0 - PRECISION_2:
        theta = math.acos(cos_value)  # tr ≥ −1 + ε^⅓ here, as cos θ ≥ −1 + ε^⅓
    else:
        theta = math.sqrt(2.0 * (1.0 - cos_value) + EPS * EPS)
    v0 = 0.5 * (Rn[2, 1] - Rn[1, 2])
    v1 = 0.5 * (Rn[0, 2] - Rn[2, 0])
    v2 = 0.5 * (Rn[1, 0] - Rn[0, 1])
    if theta >= PRECISION_2:
        t = theta / math.sin(theta)
    else:
        squared = dot3(v0, v1, v2, v0, v1, v2)
        t = (1.0 + squared / 6.0) + squared * squared * 3.0 / 40.0
    w[0] = t * v0
    w[1] = t * v1
    w[2] = t * v2
    return theta


@numba.njit(cache=True)
def log6(T: Any, out: Any) -> None:  # pragma: no cover - compiled
    """pinocchio's ``log6`` of a (3 × 4) pose into ``out`` (6,) = ``[v ; w]``: ``w`` from
    :func:`log3`, ``v = α p − ½ w × p + β (w·p) w`` with ``α = θ sin θ / (2(1 − cos θ))``,
    ``β = 1/θ² − sin θ / (2θ(1 − cos θ))`` (Taylor series in ``t² = ‖vee(R − Rᵀ)/2‖²`` when
    ``tr R ≥ 3 − ε^⅓``)."""
    a0 = 0.5 * (T[2, 1] - T[1, 2])
    a1 = 0.5 * (T[0, 2] - T[2, 0])
    a2 = 0.5 * (T[1, 0] - T[0, 1])
    t2 = dot3(a0, a1, a2, a0, a1, a2)
    tr = T[0, 0] + (T[1, 1] + T[2, 2])
    w = out[3:6]
    theta = log3(T[:, :3], w)
    if tr >= 3.0 - PRECISION_2:
        alpha = (1.0 - t2 / 12.0) - t2 * t2 / 720.0
        beta = 1.0 / 12.0 + t2 / 720.0
    else:
        st = math.sin(theta)
        ct = math.cos(theta)
        alpha = theta * st / (2.0 * (1.0 - ct))
        beta = 1.0 / (theta * theta) - st / (2.0 * theta * (1.0 - ct))
    p0, p1, p2 = T[0, 3], T[1, 3], T[2, 3]
    w0, w1, w2 = w[0], w[1], w[2]
    b = beta * dot3(w0, w1, w2, p0, p1, p2)
    out[0] = (alpha * p0 - 0.5 * (w1 * p2 - w2 * p1)) + b * w0
    out[1] = (alpha * p1 - 0.5 * (w2 * p0 - w0 * p2)) + b * w1
    out[2] = (alpha * p2 - 0.5 * (w0 * p1 - w1 * p0)) + b * w2


#: :func:`correct_and_invert`'s status: done, or a Newton step met an exactly singular ``Jf``
#: (the caller then runs its damped path from the start)
DONE, SINGULAR_STEP = 0, 1


@numba.njit(cache=True)
def correct_and_invert(geometry: Any, T_world_o1: Any, T_world_o2: Any, chi: Any,
                       chi_velocity: Any, dt: float, tolerance: float, max_iterations: int,
                       outputs: Any, Jf_inv_columns: Any) -> Any:  # pragma: no cover
    """A square VKC's update (n = 6), the same operations as the pinocchio path of
    :meth:`studio.tasks.vkc.VirtualKinematicChain.update`:

    ``T_o1_o2 = T_world_o1⁻¹ T_world_o2`` (poses: at least 3 × 4); the prediction
    ``χf + dt χ̇f``; Newton iterations ``χf ← χf + Jf⁻¹ e`` with
    ``e = log6(T(χf)⁻¹ T_o1_o2)`` (LAPACK's ``dgesv``) until ``‖e‖ < tolerance`` (``‖e‖²``
    by NumPy's ``ddot``) or ``max_iterations``; the result into ``chi`` (n,), then ``Jf``
    at it, ``Ad(T_world_o2⁻¹)`` and ``T_o1_o2`` into ``outputs`` (flat: 6n, 36, 12
    entries, row-major) and ``Jf⁻¹`` into ``Jf_inv_columns`` (column-major). The joint
    kinds are ``geometry[:n, 3, 3]``. Returns ``(status, iterations, ‖e‖, rcond)`` with
    ``rcond`` the pivot ratio of ``Jf``'s LU; at :data:`SINGULAR_STEP`, ``chi`` is as it
    was and the outputs are incomplete."""
    n = chi.shape[0]
    Jf = outputs[:6 * n].reshape((6, n))
    Ad_o2_world = outputs[6 * n:6 * n + 36].reshape((6, 6))
    T_o1_o2 = outputs[6 * n + 36:6 * n + 48].reshape((3, 4))
    kinds = np.empty(n, dtype=np.int64)
    for i in range(n):
        kinds[i] = int(geometry[i, 3, 3])
    act_inverse(T_world_o1, T_world_o2, T_o1_o2)
    x = np.empty(n)
    for i in range(n):
        x[i] = chi[i] + dt * chi_velocity[i]
    poses = np.empty((n, 3, 4))
    J_world = np.empty((6, n))
    T_chain = np.empty((3, 4))
    T_error = np.empty((3, 4))
    error = np.empty(6)
    step = np.empty(n)
    iterations = 0
    while True:
        chain_pose_and_jacobian(kinds, geometry, x, poses, J_world, T_chain, Jf)
        act_inverse(T_chain, T_o1_o2, T_error)
        log6(T_error, error)
        norm = math.sqrt(numpy_blas.ddot(error, error))
        if norm < tolerance or iterations >= max_iterations:
            break
        if lapack_kernels.solve_vector(Jf, error, step) != 0:
            return SINGULAR_STEP, iterations, norm, 0.0
        for i in range(n):
            x[i] = x[i] + step[i]
        iterations += 1
    chi[:] = x
    rcond = lapack_kernels.invert(Jf, Jf_inv_columns)
    action_matrix_inverse(T_world_o2, Ad_o2_world)
    return DONE, iterations, norm, rcond
