"""Teaching mode: what the last control tick computed for one task, and why.

For a configured :class:`~studio.application.Application` that has ticked, and one of its
constraint-controllers (the "task"), :func:`inspect_tick` gathers

* the task's VKC: feature coordinates ``χf`` (nf,) [m, rad], its Jacobian ``Jf`` (6 × nf)
  in the tip frame o2 (pinocchio ``LOCAL``: ``T(χf + δ) ≈ T(χf) exp(Jf δ)``, rows
  ``vx vy vz ωx ωy ωz`` [m/s, rad/s] per unit rate of each feature coordinate) and the loop
  closure: the pose error norm ``‖log6(T(χf)⁻¹ T_o1_o2)‖`` left after the tick's Newton
  correction (dimensionless mix of m and rad, tolerance 1e-10) and its iterations;
* the CC: outputs ``y = Cf χf + Cq q`` (m,), desired values ``yd`` and ``ẏd`` from the
  trajectory, the error ``yd − y`` (angles wrapped), and the desired output velocity
  ``ẏ°d = ẏd + Kp (yd − y)`` [unit of y / s];
* its rows of the level matrix ``A = Cq + Cf H`` (m × n) [unit of y / unit of q], exactly as
  the tick stacked them into its priority level, and its weights ``Wy`` (m,);
* per priority level ``k`` (1 = highest) what it contributed to the joint velocities:
  ``Δq̇_k = q̇(levels 1..k) − q̇(levels 1..k−1)`` [rad/s, m/s], each ``q̇(levels 1..k)``
  solved by a *separate* solver of the tick's type and options on *copies* of the tick's
  levels (and the tick's joint-velocity bounds), never by touching the application's solver.
  The contributions telescope: ``Σ_k Δq̇_k = q̇(all levels)``; for the deterministic WDLS
  solver that is the tick's ``q̇d`` to rounding (``sum_error``);
* the null-space projection made visible: ``effect[k][h] = ‖Ly_h A_h Δq̇_k‖`` over the
  equality rows of level ``h`` (an inequality row, a range output's ``ẏmin ≤ a q̇ ≤ ẏmax``,
  asks nothing inside its bounds and is left out; its bounds are given per level), how much
  level ``k``'s contribution changes the (weighted) output velocities of level ``h``. Under
  strict priorities (WDLS, cascade QP without active bounds) ``effect[k][h] ≈ 0`` for every
  higher level ``h < k``: ``Δq̇_k`` lies in the null space of the higher levels' rows.
  ``wq_inner[k][h] = Δq̇_kᵀ Wq Δq̇_h`` shows the same in the joint weights' metric (WDLS:
  the contributions are ``Wq``-orthogonal).

Everything is copied: the result stays valid after the application ticks again. Call it
between ticks (the back end does, in the runner's command queue).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from studio.application import SOLVERS, Application
from studio.solvers.levels import PriorityLevel
from studio.spatial import FloatArray
from studio.tasks.constraint import ConstraintController

__all__ = [
    "IntrospectionError",
    "LevelContribution",
    "LoopClosure",
    "TaskIntrospection",
    "TickIntrospection",
    "angular_units",
    "inspect_tick",
    "joint_units",
    "level_contributions",
]

#: Twist components of the rows of ``Jf`` (body twist of o2 relative to o1, in o2).
TWIST_ROWS = ("vx", "vy", "vz", "wx", "wy", "wz")


class IntrospectionError(ValueError):
    """The tick cannot be inspected (no tick yet, unknown task)."""


@dataclass(frozen=True)
class LoopClosure:
    """The loop closure ``T(χf) = T_o1_o2(q)`` of a VKC after the tick's correction.

    Attributes:
        residual: ``‖log6(T(χf)⁻¹ T_o1_o2)‖`` after the correction (m and rad mixed).
        iterations: Newton iterations of the tick's correction (1 is the rule).
        near_singular: whether ``Jf`` was near a singularity (damped inverse used).
        rcond: LU pivot ratio of ``Jf`` (a cheap conditioning estimate, 1 = best).
    """

    residual: float
    iterations: int
    near_singular: bool
    rcond: float


@dataclass(frozen=True)
class LevelContribution:
    """What priority level ``index + 1`` asked and contributed in the tick.

    Attributes:
        index: 0-based level index (level 1 is index 0).
        priority: the CCs' priority number of the level.
        rows: ``CC.output`` per row of the level.
        A: (m_k, n) the level matrix as stacked by the tick [unit of y / unit of q].
        ydot: (m_k,) its right-hand side ``ẏ°d`` (minus any feed-forward) [unit of y / s].
        wy: (m_k,) its weights ``Wy`` (0: the row is off).
        delta_qdot: (n,) ``Δq̇_k = q̇(1..k) − q̇(1..k−1)`` [rad/s, m/s].
        qdot_cumulative: (n,) ``q̇(1..k)``.
        achieved: (m_k,) ``A_k q̇`` of all levels' q̇: the output velocities obtained.
        inequality: (m_k,) whether a row is an inequality (a range output's bounds).
        ydot_min, ydot_max: (m_k,) bounds ``ẏmin ≤ (A q̇)_i ≤ ẏmax`` of inequality rows
            (−inf/+inf: none, and on equality rows).
    """

    index: int
    priority: int
    rows: list[str]
    A: FloatArray
    ydot: FloatArray
    wy: FloatArray
    delta_qdot: FloatArray
    qdot_cumulative: FloatArray
    achieved: FloatArray
    inequality: list[bool]
    ydot_min: FloatArray
    ydot_max: FloatArray


@dataclass(frozen=True)
class TaskIntrospection:
    """The selected task (CC) in the tick; see the module docstring for the symbols.

    Attributes:
        name: the CC.
        vkc: its VKC's name (None: a CC on joints only).
        priority, level: its priority number and 0-based level index.
        level_rows: (start, stop) of its rows inside the level's ``A``.
        feature_names, feature_units: the VKC's feature coordinates and their units.
        chi_f: (nf,) ``χf`` [m, rad].
        Jf: (6, nf) chain Jacobian at o2 (rows :data:`TWIST_ROWS`).
        closure: the VKC's loop closure (None without a VKC).
        outputs, output_units, output_kinds: per output: name, unit, equality/range.
        y, yd, yd_dot, error, ydot_desired: (m,) the CC's outputs and control law.
        A: (m, n) its rows of the level matrix; wy: (m,) their weights ``Wy``.
    """

    name: str
    vkc: str | None
    priority: int
    level: int
    level_rows: tuple[int, int]
    feature_names: list[str]
    feature_units: list[str]
    chi_f: FloatArray
    Jf: FloatArray
    closure: LoopClosure | None
    outputs: list[str]
    output_units: list[str]
    output_kinds: list[str]
    y: FloatArray
    yd: FloatArray
    yd_dot: FloatArray
    error: FloatArray
    ydot_desired: FloatArray
    A: FloatArray
    wy: FloatArray


@dataclass(frozen=True)
class TickIntrospection:
    """The last tick of an application, seen from one task.

    Attributes:
        tick: the tick's step number (0 = the first tick); time: its time [s].
        solver: the solver type (``wdls``, ``weighted_qp``, ``cascade_qp``).
        joints, joint_units: the stacked robot joints (``Robot.joint``) and rad/m.
        q: (n,) the joint positions the tick used.
        qdot: (n,) the solver's ``q̇d`` in the tick.
        qdot_sum: (n,) ``Σ_k Δq̇_k`` (the separate solver's result for all levels).
        sum_error: ``‖Σ_k Δq̇_k − q̇d‖`` (≈ 1e-15 for WDLS; QP solvers: their tolerance).
        wq: (n,) the joint weights ``Wq`` (inf: a locked joint, whatever the solver).
        bounds: (lower, upper) joint-velocity bounds the tick gave the solver, or None.
        task: the selected task.
        levels: per priority level, highest first.
        effect: (L, L) ``effect[k][h] = ‖Ly_h A_h Δq̇_k‖`` (equality rows of ``h``).
        wq_inner: (L, L) ``Δq̇_kᵀ Wq Δq̇_h``.
        closures: the loop closure of every VKC, by name.
    """

    tick: int
    time: float
    solver: str
    joints: list[str]
    joint_units: list[str]
    q: FloatArray
    qdot: FloatArray
    qdot_sum: FloatArray
    sum_error: float
    wq: FloatArray
    bounds: tuple[FloatArray, FloatArray] | None
    task: TaskIntrospection
    levels: list[LevelContribution]
    effect: FloatArray
    wq_inner: FloatArray
    closures: dict[str, LoopClosure]


def joint_units(app: Application) -> list[str]:
    """``rad`` (revolute) or ``m`` (prismatic) per stacked robot joint."""
    units: list[str] = []
    for robot in app.scene.robots.values():
        for joint_id in range(1, robot.model.njoints):
            shortname = robot.model.joints[joint_id].shortname()
            units.append("m" if "JointModelP" in shortname else "rad")
    return units


def _copy_level(level: PriorityLevel) -> PriorityLevel:
    """A deep copy of a priority level (the separate solver must not see the tick's buffers)."""
    return PriorityLevel(
        level.A.copy(),
        level.ydot.copy(),
        level.wy.copy(),
        None if level.inequality is None else level.inequality.copy(),
        None if level.ydot_min is None else level.ydot_min.copy(),
        None if level.ydot_max is None else level.ydot_max.copy(),
    )


def level_contributions(
    app: Application, levels: Sequence[PriorityLevel] | None = None
) -> list[FloatArray]:
    """``q̇(levels 1..k)`` for k = 1..L, each from a fresh solver of the application's type.

    Args:
        app: a configured application that has ticked (its solver type, options, ``Wq``
            and the last tick's joint-velocity bounds are used).
        levels: the levels to solve (default: copies of the application's, as the last
            tick left them).

    Returns:
        L arrays (n,) [rad/s, m/s]: the cumulative solutions; their differences are the
        levels' contributions ``Δq̇_k``.
    """
    if app.solver is None:
        raise IntrospectionError("the application has no solver")
    kind = type(app.solver)
    if kind not in SOLVERS.values():
        raise IntrospectionError(f"unknown solver class {kind.__name__}")
    copies = [_copy_level(level) for level in (levels if levels is not None else app.levels)]
    wq = app.joint_weights.copy()
    bounds = app.last_tick_bounds
    cumulative: list[FloatArray] = []
    for k in range(1, len(copies) + 1):
        solver = kind(**app.solver_options)  # a twin: a fresh instance per prefix
        prefix = copies[:k]
        if bounds is not None:
            qdot = solver.solve(prefix, wq=wq, lower=bounds[0].copy(), upper=bounds[1].copy())
        else:
            qdot = solver.solve(prefix, wq=wq)
        cumulative.append(np.array(qdot, dtype=float))
    return cumulative


def angular_units(angular: FloatArray) -> list[str]:
    """``rad`` where ``angular`` flags an angle (> 0), else ``m``, per row."""
    return ["rad" if flag > 0 else "m" for flag in angular]


def _task(app: Application, cc: ConstraintController) -> TaskIntrospection:
    level = app.level_priorities.index(cc.priority)
    start = 0
    for other in app.ccs.values():
        if other.priority != cc.priority:
            continue
        if other is cc:
            break
        start += other.dimension
    stop = start + cc.dimension
    buffers = app.levels[level]
    vkc = cc.vkc
    closure = None
    if vkc is not None:
        closure = LoopClosure(
            float(vkc.residual), int(vkc.iterations), bool(vkc.near_singular), float(vkc.rcond)
        )
    return TaskIntrospection(
        name=cc.name,
        vkc=vkc.name if vkc is not None else None,
        priority=cc.priority,
        level=level,
        level_rows=(start, stop),
        feature_names=list(vkc.feature_names) if vkc is not None else [],
        feature_units=angular_units(vkc.angular) if vkc is not None else [],
        chi_f=vkc.feature_coordinates.copy() if vkc is not None else np.zeros(0),
        Jf=vkc.Jf.copy() if vkc is not None else np.zeros((6, 0)),
        closure=closure,
        outputs=list(cc.output_names),
        output_units=cc.output_units,
        output_kinds=list(cc.kinds),
        y=np.array(cc.y, dtype=float),
        yd=np.array(cc.yd, dtype=float),
        yd_dot=np.array(cc.yd_dot, dtype=float),
        error=np.array(cc.error, dtype=float),
        ydot_desired=np.array(cc.ydot_desired, dtype=float),
        A=buffers.A[start:stop].copy(),
        wy=buffers.wy[start:stop].copy(),
    )


def _level_effects(contributions: list[LevelContribution], wq: FloatArray
                   ) -> tuple[FloatArray, FloatArray]:
    """``effect[k, h] = ‖√Wy_h (A_h Δq̇_k)‖`` over the equality rows of level h, and
    ``wq_inner[k, h] = Δq̇_kᵀ Wq Δq̇_h``."""
    count = len(contributions)
    effect = np.zeros((count, count))
    wq_inner = np.zeros((count, count))
    for k, contribution in enumerate(contributions):
        for h, other in enumerate(contributions):
            # equality rows only: an inequality row asks nothing inside its bounds
            equality = np.where(other.inequality, 0.0, np.sqrt(other.wy))
            weighted = equality * (other.A @ contribution.delta_qdot)
            effect[k, h] = float(np.linalg.norm(weighted))
            wq_inner[k, h] = float(contribution.delta_qdot @ (wq * other.delta_qdot))
    return effect, wq_inner


def inspect_tick(app: Application, task: str) -> TickIntrospection:
    """The last tick of ``app`` seen from CC ``task`` (see the module docstring).

    Raises:
        IntrospectionError: the application has not solved a tick yet, or ``task`` is not
            one of its CCs.
    """
    if not app.configured or app.last_tick_step is None:
        raise IntrospectionError(
            "no control tick has been solved yet: step one tick first (Step)"
        )
    if task not in app.ccs:
        raise IntrospectionError(
            f"unknown task {task!r} (constraint-controllers: {', '.join(app.ccs) or 'none'})"
        )
    cumulative = level_contributions(app)
    n = app.scene.n_joints
    previous = np.zeros(n)
    deltas: list[FloatArray] = []
    for qdot_k in cumulative:
        deltas.append(qdot_k - previous)
        previous = qdot_k
    qdot_sum = cumulative[-1] if cumulative else np.zeros(n)
    qdot_tick = np.array(app.last_tick_qdot, dtype=float)
    contributions: list[LevelContribution] = []
    for index, level in enumerate(app.levels):
        m = level.dimension
        inequality = np.zeros(m, dtype=bool) if level.inequality is None else level.inequality
        contributions.append(
            LevelContribution(
                index=index,
                priority=app.level_priorities[index],
                rows=list(app.row_labels[index]),
                A=level.A.copy(),
                ydot=level.ydot.copy(),
                wy=level.wy.copy(),
                delta_qdot=deltas[index],
                qdot_cumulative=cumulative[index],
                achieved=level.A @ qdot_sum,
                inequality=[bool(flag) for flag in inequality],
                ydot_min=(
                    np.full(m, -np.inf) if level.ydot_min is None else level.ydot_min.copy()
                ),
                ydot_max=(
                    np.full(m, np.inf) if level.ydot_max is None else level.ydot_max.copy()
                ),
            )
        )
    # a locked joint (wq = inf for WDLS) has δq̇ = 0 in every level: any finite weight will do
    wq = app.joint_weight_settings.for_solver(True)
    effect, wq_inner = _level_effects(contributions, wq)
    bounds = app.last_tick_bounds
    closures = {
        name: LoopClosure(
            float(vkc.residual), int(vkc.iterations), bool(vkc.near_singular), float(vkc.rcond)
        )
        for name, vkc in app.vkcs.items()
    }
    return TickIntrospection(
        tick=app.last_tick_step,
        time=app.last_tick_step * app.dt,
        solver=app.solver.name if app.solver is not None else "",
        joints=app.scene.joint_names(),
        joint_units=joint_units(app),
        q=np.array(app.last_tick_q, dtype=float),
        qdot=qdot_tick,
        qdot_sum=qdot_sum,
        sum_error=float(np.linalg.norm(qdot_sum - qdot_tick)),
        wq=app.joint_weight_settings.for_solver(False).copy(),  # inf: a locked joint
        bounds=None if bounds is None else (bounds[0].copy(), bounds[1].copy()),
        task=_task(app, app.ccs[task]),
        levels=contributions,
        effect=effect,
        wq_inner=wq_inner,
        closures=closures,
    )
