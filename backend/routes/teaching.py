"""Teaching mode: ``GET /api/teaching/tick?task=NAME``, the last tick seen from one task.

The numbers come from :func:`studio.introspection.inspect_tick`, computed in the runner's
command queue (between two ticks, so ``χf``, the CCs and the level buffers belong to the
same tick). It answers while the session is ``idle``, ``paused`` or in ``error`` (then the
last tick before the fault); while it is ``running`` it answers 409: teaching is step mode
(``POST /api/run/pause``, then ``POST /api/run/step {"count": 1}``), and solving the levels
again for the per-level contributions would cost the real-time thread its deadlines.
Before the first solved tick it answers 409 too. Non-finite numbers (open bounds) are
``null`` in the JSON.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

from fastapi import APIRouter
from pydantic import BaseModel, Field

from backend.commands import CommandError
from backend.errors import ERROR_RESPONSES
from backend.routes import SessionDep
from backend.runner import Runner
from backend.state import RunState
from studio.introspection import (
    TWIST_ROWS,
    IntrospectionError,
    LevelContribution,
    LoopClosure,
    TickIntrospection,
    inspect_tick,
)
from studio.spatial import FloatArray

router = APIRouter(prefix="/api/teaching", tags=["teaching"], responses=ERROR_RESPONSES)

Vector = list[float | None]
Matrix = list[Vector]


def _vector(values: Iterable[float]) -> Vector:
    """Floats for JSON: inf and NaN become None."""
    return [float(v) if math.isfinite(v) else None for v in values]


def _matrix(array: FloatArray) -> Matrix:
    return [_vector(row) for row in array.tolist()]


class ClosureModel(BaseModel):
    """A VKC's loop closure ``T(χf) = T_o1_o2(q)`` after the tick's Newton correction."""

    residual: float = Field(description="‖log6(T(χf)⁻¹ T_o1_o2)‖ after the correction")
    iterations: int = Field(description="Newton iterations of the tick's correction")
    near_singular: bool
    rcond: float = Field(description="LU pivot ratio of Jf (1 = well conditioned)")


class TaskModel(BaseModel):
    """The selected CC and its VKC in the tick (units: m, rad; rates per second)."""

    name: str
    vkc: str | None
    priority: int
    level: int = Field(description="0-based index of its priority level")
    level_rows: list[int] = Field(description="[start, stop) of its rows in the level's A")
    feature_names: list[str]
    feature_units: list[str]
    chi_f: Vector = Field(description="feature coordinates χf [m, rad]")
    Jf: Matrix = Field(description="6 × nf chain Jacobian at o2 (rows Jf_rows)")
    Jf_rows: list[str]
    closure: ClosureModel | None
    outputs: list[str]
    output_units: list[str]
    output_kinds: list[str] = Field(description="equality or range per output")
    y: Vector
    yd: Vector
    yd_dot: Vector = Field(description="ẏd of the trajectory")
    error: Vector = Field(description="yd − y (angles wrapped)")
    ydot_desired: Vector = Field(description="ẏ°d = ẏd + Kp (yd − y)")
    A: Matrix = Field(description="m × n rows A = Cq + Cf H as stacked into the level")
    wy: Vector = Field(description="Wy = Wy_global · Wy_local per row")


class LevelModel(BaseModel):
    """One priority level and what it contributed to q̇."""

    index: int
    priority: int
    rows: list[str]
    A: Matrix
    ydot: Vector
    wy: Vector
    inequality: list[bool]
    ydot_min: Vector
    ydot_max: Vector
    delta_qdot: Vector = Field(description="Δq̇_k = q̇(1..k) − q̇(1..k−1) [rad/s, m/s]")
    qdot_cumulative: Vector
    achieved: Vector = Field(description="A_k q̇ of the tick's q̇ (all levels)")


class BoundsModel(BaseModel):
    """Joint-velocity bounds the tick gave the solver (null: unbounded)."""

    lower: Vector
    upper: Vector


class TeachingTick(BaseModel):
    """The last solved tick of the session, seen from one task."""

    tick: int = Field(description="step number of the inspected tick (0 = first)")
    time: float = Field(description="its time [s]")
    steps: int = Field(description="ticks the session has made now")
    state: str
    stale: bool = Field(description="time went on without a solved tick (skills standing "
                        "still): the numbers are of an older tick")
    solver: str
    tasks: list[str] = Field(description="every CC of the session (for the task picker)")
    joints: list[str]
    joint_units: list[str]
    q: Vector
    qdot: Vector = Field(description="the solver's q̇d in the tick")
    qdot_sum: Vector = Field(description="Σ_k Δq̇_k")
    sum_error: float = Field(description="‖Σ_k Δq̇_k − q̇d‖")
    wq: Vector
    bounds: BoundsModel | None
    task: TaskModel
    levels: list[LevelModel]
    effect: Matrix = Field(description="effect[k][h] = ‖Ly_h A_h Δq̇_k‖ (equality rows)")
    wq_inner: Matrix = Field(description="Δq̇_kᵀ Wq Δq̇_h")
    closures: dict[str, ClosureModel]


def _closure(closure: LoopClosure) -> ClosureModel:
    return ClosureModel(
        residual=closure.residual,
        iterations=closure.iterations,
        near_singular=closure.near_singular,
        rcond=closure.rcond,
    )


def _level(level: LevelContribution) -> LevelModel:
    return LevelModel(
        index=level.index,
        priority=level.priority,
        rows=level.rows,
        A=_matrix(level.A),
        ydot=_vector(level.ydot),
        wy=_vector(level.wy),
        inequality=level.inequality,
        ydot_min=_vector(level.ydot_min),
        ydot_max=_vector(level.ydot_max),
        delta_qdot=_vector(level.delta_qdot),
        qdot_cumulative=_vector(level.qdot_cumulative),
        achieved=_vector(level.achieved),
    )


def teaching_model(
    report: TickIntrospection, *, steps: int, state: str, tasks: list[str]
) -> TeachingTick:
    """The wire form of an introspection report."""
    task = report.task
    return TeachingTick(
        tick=report.tick,
        time=report.time,
        steps=steps,
        state=state,
        stale=steps != report.tick + 1,
        solver=report.solver,
        tasks=tasks,
        joints=report.joints,
        joint_units=report.joint_units,
        q=_vector(report.q),
        qdot=_vector(report.qdot),
        qdot_sum=_vector(report.qdot_sum),
        sum_error=report.sum_error,
        wq=_vector(report.wq),
        bounds=None if report.bounds is None else BoundsModel(
            lower=_vector(report.bounds[0]), upper=_vector(report.bounds[1])
        ),
        task=TaskModel(
            name=task.name,
            vkc=task.vkc,
            priority=task.priority,
            level=task.level,
            level_rows=list(task.level_rows),
            feature_names=task.feature_names,
            feature_units=task.feature_units,
            chi_f=_vector(task.chi_f),
            Jf=_matrix(task.Jf),
            Jf_rows=list(TWIST_ROWS),
            closure=_closure(task.closure) if task.closure is not None else None,
            outputs=task.outputs,
            output_units=task.output_units,
            output_kinds=task.output_kinds,
            y=_vector(task.y),
            yd=_vector(task.yd),
            yd_dot=_vector(task.yd_dot),
            error=_vector(task.error),
            ydot_desired=_vector(task.ydot_desired),
            A=_matrix(task.A),
            wy=_vector(task.wy),
        ),
        levels=[_level(level) for level in report.levels],
        effect=_matrix(report.effect),
        wq_inner=_matrix(report.wq_inner),
        closures={name: _closure(c) for name, c in report.closures.items()},
    )


@router.get("/tick", summary="The last tick seen from one task (step mode)")
async def get_tick(session: SessionDep, task: str | None = None) -> TeachingTick:
    """χf, Jf, y, yd, ẏ°d, the task's rows of A and Wy, every level's contribution to q̇,
    the null-space check and the loop closures of the session's last solved tick.

    ``task`` defaults to the first CC. 404: unknown task; 409: the session is running
    (pause or step it) or has not solved a tick yet.
    """

    def inspect(runner: Runner) -> TeachingTick:
        if runner.state is RunState.RUNNING:
            raise CommandError(
                "the session is running: pause it (Pause) or step it one tick (Step) "
                "to inspect a tick",
                code="conflict",
            )
        app = runner.app
        names = list(app.ccs)
        if not names:
            raise CommandError("the project has no constraint-controller to inspect",
                               code="not_found", path="query.task")
        name = task if task is not None else names[0]
        if name not in app.ccs:
            raise CommandError(
                f"unknown task {name!r} (constraint-controllers: {', '.join(names)})",
                code="not_found",
                path="query.task",
            )
        try:
            report = inspect_tick(app, name)
        except IntrospectionError as error:
            raise CommandError(str(error), code="conflict") from error
        return teaching_model(report, steps=app.steps, state=runner.state.value, tasks=names)

    return await session.call("teaching", inspect)
