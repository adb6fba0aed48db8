"""Scene elements, VKCs, tasks (CCs) and the solver of the running project.

Reading is free; live edits (poses, offsets, gains, weights, setpoints, trajectories) go
through the command queue and take effect on the next tick; structural edits (add, replace,
remove) rebuild the application while the robots hold still.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Annotated

import numpy as np
import pinocchio as pin
from fastapi import APIRouter, Path

from backend.commands import CommandError
from backend.edits import (
    add_element,
    find_element,
    remove_element,
    replace_element,
    set_body_pose,
    set_frame_offset,
    set_task_parameters,
)
from backend.errors import ERROR_RESPONSES
from backend.models import (
    NAME_PATTERN,
    ObjectFrameView,
    SceneView,
    TaskLive,
    TaskPatch,
    TaskView,
)
from backend.routes import SessionDep
from backend.session import Session
from studio.project.packages import PackageError, expand_task
from studio.project.schema import (
    CCSpec,
    ObjectFrameSpec,
    ObjectSpec,
    Pose,
    RobotSpec,
    SolverSpec,
    VKCSpec,
)
from studio.spatial import xyz_rpy_from_pose

router = APIRouter(prefix="/api", responses=ERROR_RESPONSES)
Name = Annotated[str, Path(pattern=NAME_PATTERN, examples=["CC_TraceLine"])]


def _pose(T: np.ndarray) -> Pose:
    xyz, rpy = xyz_rpy_from_pose(pin.SE3(T))
    return Pose(xyz=xyz, rpy=rpy)


def _frame_view(session: Session, spec: ObjectFrameSpec) -> ObjectFrameView:
    T = session.frame.snapshot.frame_poses.get(spec.name)
    return ObjectFrameView(spec=spec, pose=_pose(T) if T is not None else Pose())


def error_by_unit(error: np.ndarray, units: Sequence[str]) -> dict[str, float]:
    """``‖e_u‖ = √(Σ_{i: unit_i = u} e_i²)`` for each unit ``u`` of the outputs (``m``,
    ``rad``): a CC's error norm per unit kind, never one norm over metres and radians."""
    kinds = np.asarray(units)
    return {unit: float(np.linalg.norm(error[kinds == unit]))
            for unit in sorted(set(units))}


def _task_view(session: Session, spec: CCSpec) -> TaskView:
    for task in session.frame.snapshot.tasks:
        if task.name == spec.name:
            units = list(task.units)
            live = TaskLive(
                y=task.y.tolist(), yd=task.yd.tolist(), error=task.error.tolist(),
                weight=task.weight.tolist(), kp=task.kp.tolist(), active=task.active,
                outputs=list(task.outputs), units=units,
                error_by_unit=error_by_unit(task.error, units) if units else {},
            )
            return TaskView(spec=spec, live=live)
    return TaskView(spec=spec)


def _check_name(name: str, item_name: str) -> None:
    if name != item_name:
        raise CommandError(f"the body names {item_name!r}, the path {name!r}", path="body.name")


# ---------------------------------------------------------------------------------- scene
@router.get("/scene", tags=["scene"], summary="Robots, objects and object frames")
async def get_scene(session: SessionDep) -> SceneView:
    """The scene with the object frames' current poses."""
    spec = session.spec
    return SceneView(
        robots=spec.robots,
        objects=spec.objects,
        object_frames=[_frame_view(session, f) for f in spec.object_frames],
    )


@router.get("/scene/robots", tags=["scene"], summary="Robots")
async def list_robots(session: SessionDep) -> list[RobotSpec]:
    """The robots of the project."""
    return session.spec.robots


@router.get("/scene/objects", tags=["scene"], summary="Objects")
async def list_objects(session: SessionDep) -> list[ObjectSpec]:
    """The objects of the project."""
    return session.spec.objects


@router.put("/scene/robots/{name}/base", tags=["scene"], summary="Move a robot's base")
async def put_robot_base(name: Name, pose: Pose, session: SessionDep) -> Pose:
    """Live: the robot's base moves on the next tick; the loops are closed again."""
    if name not in {r.name for r in session.spec.robots}:
        raise CommandError(f"unknown robot {name!r}", code="not_found")
    return await session.call("robot base", set_body_pose(name, pose))


@router.put("/scene/objects/{name}/base", tags=["scene"], summary="Move an object")
async def put_object_base(name: Name, pose: Pose, session: SessionDep) -> Pose:
    """Live: the object moves on the next tick; its frames and the loops follow."""
    if name not in {o.name for o in session.spec.objects}:
        raise CommandError(f"unknown object {name!r}", code="not_found")
    return await session.call("object pose", set_body_pose(name, pose))


@router.get("/scene/object-frames", tags=["scene"], summary="Object frames")
async def list_frames(session: SessionDep) -> list[ObjectFrameView]:
    """Every object frame with its current pose."""
    return [_frame_view(session, f) for f in session.spec.object_frames]


@router.post("/scene/object-frames", tags=["scene"], status_code=201, summary="Add a frame")
async def add_frame(item: ObjectFrameSpec, session: SessionDep) -> ObjectFrameSpec:
    """Add an object frame (rebuilds the application)."""
    await session.restructure(add_element("object_frames", item))
    return item


@router.get("/scene/object-frames/{name}", tags=["scene"], summary="An object frame")
async def get_frame(name: Name, session: SessionDep) -> ObjectFrameView:
    """One object frame with its current pose."""
    spec = find_element(session.spec, "object_frames", name)
    assert isinstance(spec, ObjectFrameSpec)
    return _frame_view(session, spec)


@router.put("/scene/object-frames/{name}", tags=["scene"], summary="Replace a frame")
async def put_frame(name: Name, item: ObjectFrameSpec, session: SessionDep) -> ObjectFrameSpec:
    """Replace an object frame (rebuilds the application)."""
    _check_name(name, item.name)
    await session.restructure(replace_element("object_frames", name, item))
    return item


@router.put("/scene/object-frames/{name}/offset", tags=["scene"], summary="Move a frame")
async def put_frame_offset(name: Name, offset: Pose, session: SessionDep) -> Pose:
    """Live: change the frame's offset on its segment, effective on the next tick."""
    find_element(session.spec, "object_frames", name)
    return await session.call("frame offset", set_frame_offset(name, offset))


@router.delete("/scene/object-frames/{name}", tags=["scene"], status_code=204,
               summary="Remove a frame")
async def delete_frame(name: Name, session: SessionDep) -> None:
    """Remove an object frame (422 while a VKC uses it)."""
    await session.restructure(remove_element("object_frames", name))


# ----------------------------------------------------------------------------------- VKCs
@router.get("/vkcs", tags=["vkcs"], summary="Virtual kinematic chains")
async def list_vkcs(session: SessionDep) -> list[VKCSpec]:
    """Every VKC of the project."""
    return session.spec.virtual_kinematic_chains


@router.post("/vkcs", tags=["vkcs"], status_code=201, summary="Add a VKC")
async def add_vkc(item: VKCSpec, session: SessionDep) -> VKCSpec:
    """Add a VKC (rebuilds the application)."""
    await session.restructure(add_element("vkcs", item))
    return item


@router.get("/vkcs/{name}", tags=["vkcs"], summary="A VKC")
async def get_vkc(name: Name, session: SessionDep) -> VKCSpec:
    """One VKC."""
    item = find_element(session.spec, "vkcs", name)
    assert isinstance(item, VKCSpec)
    return item


@router.put("/vkcs/{name}", tags=["vkcs"], summary="Replace a VKC")
async def put_vkc(name: Name, item: VKCSpec, session: SessionDep) -> VKCSpec:
    """Replace a VKC (rebuilds the application)."""
    _check_name(name, item.name)
    await session.restructure(replace_element("vkcs", name, item))
    return item


@router.delete("/vkcs/{name}", tags=["vkcs"], status_code=204, summary="Remove a VKC")
async def delete_vkc(name: Name, session: SessionDep) -> None:
    """Remove a VKC (422 while a task uses it)."""
    await session.restructure(remove_element("vkcs", name))


# ---------------------------------------------------------------------------------- tasks
def _package_ccs(session: Session) -> list[CCSpec]:
    """The CCs of the project's imported task packages (``tasks:``), as they were expanded."""
    ccs: list[CCSpec] = []
    for task in session.spec.tasks:
        try:
            _vkc, task_ccs = expand_task(task, session.project_dir)
        except PackageError:
            continue  # the project would not have built: nothing of it runs
        ccs.extend(task_ccs)
    return ccs


@router.get("/tasks", tags=["tasks"], summary="Constraint-controllers")
async def list_tasks(session: SessionDep) -> list[TaskView]:
    """Every CC with its live values: the project's own, then those of imported packages."""
    own = [_task_view(session, cc) for cc in session.spec.constraint_controllers]
    return own + [_task_view(session, cc) for cc in _package_ccs(session)]


@router.post("/tasks", tags=["tasks"], status_code=201, summary="Add a task")
async def add_task(item: CCSpec, session: SessionDep) -> TaskView:
    """Add a CC (rebuilds the application)."""
    await session.restructure(add_element("tasks", item))
    return TaskView(spec=item)


@router.get("/tasks/{name}", tags=["tasks"], summary="A task")
async def get_task(name: Name, session: SessionDep) -> TaskView:
    """One CC with its live values."""
    item = find_element(session.spec, "tasks", name)
    assert isinstance(item, CCSpec)
    return _task_view(session, item)


@router.put("/tasks/{name}", tags=["tasks"], summary="Replace a task")
async def put_task(name: Name, item: CCSpec, session: SessionDep) -> TaskView:
    """Replace a CC (rebuilds the application)."""
    _check_name(name, item.name)
    await session.restructure(replace_element("tasks", name, item))
    return TaskView(spec=item)


@router.patch("/tasks/{name}", tags=["tasks"], summary="Change gains, weights, desired values")
async def patch_task(name: Name, patch: TaskPatch, session: SessionDep) -> TaskView:
    """Live: change ``kp``, ``weights``, activation, a setpoint or trajectory parameters;
    effective on the next tick."""
    spec = await session.call(
        "task parameters",
        set_task_parameters(
            name,
            kp=patch.kp,
            weights=patch.weights,
            active=patch.active,
            global_weight=patch.global_weight,
            setpoint=patch.setpoint,
            trajectory=patch.trajectory,
        ),
    )
    return _task_view(session, spec)


@router.delete("/tasks/{name}", tags=["tasks"], status_code=204, summary="Remove a task")
async def delete_task(name: Name, session: SessionDep) -> None:
    """Remove a CC (rebuilds the application)."""
    await session.restructure(remove_element("tasks", name))


# --------------------------------------------------------------------------------- solver
@router.get("/solver", tags=["solver"], summary="The solver")
async def get_solver(session: SessionDep) -> SolverSpec:
    """The priority solver of the project."""
    return session.spec.solver


@router.put("/solver", tags=["solver"], summary="Replace the solver")
async def put_solver(item: SolverSpec, session: SessionDep) -> SolverSpec:
    """Choose another solver or options (rebuilds the application)."""
    await session.restructure(lambda spec: spec.model_copy(update={"solver": item}))
    return item
