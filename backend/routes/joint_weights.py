"""Joint weights ``Wq`` and locked joints of a robot in the running session (live).

``GET /api/scene/robots/{name}/joint-weights`` reads them, ``PUT`` changes them between two
ticks (validated all at once: unknown joints, weights not finite and > 0 are refused with
nothing changed) and keeps the session's project in step, so that saving writes them.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Annotated

from fastapi import APIRouter, Path
from pydantic import BaseModel, ConfigDict, Field

from backend.commands import CommandError
from backend.errors import ERROR_RESPONSES
from backend.models import NAME_PATTERN
from backend.routes import SessionDep
from backend.runner import Runner
from studio.application import ConfigurationError
from studio.project.bounds import FEW, Real
from studio.project.bounds import Name as JointName

router = APIRouter(prefix="/api", responses=ERROR_RESPONSES)
Name = Annotated[str, Path(pattern=NAME_PATTERN, examples=["Robot"])]


class JointWeightsView(BaseModel):
    """A robot's joint weights (cost: larger = the joint moves less) and locked joints."""

    robot: str = Field(examples=["Robot"])
    weights: dict[str, float] = Field(
        examples=[{"panda_joint1": 10.0, "panda_joint2": 1.0}],
        description="joint → weight Wq (finite, > 0); a locked joint keeps its weight",
    )
    locked: list[str] = Field(
        examples=[["panda_joint7"]],
        description="joints that do not move (Wq → ∞: WDLS drops them, QP solvers bound "
        "their velocity to 0)",
    )


class JointWeightsPatch(BaseModel):
    """New joint weights and/or locked joints (omitted: unchanged)."""

    model_config = ConfigDict(extra="forbid")

    weights: Annotated[Real | list[Real] | dict[JointName, Real], FEW] | None = Field(
        default=None,
        examples=[{"panda_joint1": 10.0}],
        description="one weight for all joints, one per joint in order, or {joint: weight} "
        "for some (the others keep theirs)",
    )
    locked: Annotated[list[JointName], FEW] | None = Field(
        default=None, examples=[["panda_joint7"]], description="all the locked joints"
    )


def _view(runner: Runner, robot: str) -> JointWeightsView:
    settings = runner.app.joint_weight_settings
    return JointWeightsView(
        robot=robot, weights=settings.robot_weights(robot), locked=settings.robot_locked(robot)
    )


def _known(runner: Runner, robot: str) -> None:
    if robot not in runner.app.scene.robots:
        known = ", ".join(runner.app.scene.robots) or "none"
        raise CommandError(f"unknown robot {robot!r} (robots: {known})", code="not_found")


def read_joint_weights(robot: str) -> Callable[[Runner], JointWeightsView]:
    """A runner action returning a robot's joint weights."""

    def action(runner: Runner) -> JointWeightsView:
        _known(runner, robot)
        return _view(runner, robot)

    return action


def set_joint_weights(robot: str, patch: JointWeightsPatch) -> Callable[[Runner], JointWeightsView]:
    """A runner action setting a robot's joint weights on the next tick (and in the spec)."""

    def action(runner: Runner) -> JointWeightsView:
        _known(runner, robot)
        try:
            runner.app.set_joint_weights(robot, patch.weights, patch.locked)
        except ConfigurationError as error:
            raise CommandError(str(error), path="body") from error
        view = _view(runner, robot)
        robots = [
            spec.model_copy(
                update={"joint_weights": view.weights, "locked_joints": view.locked}
            )
            if spec.name == robot
            else spec
            for spec in runner.spec.robots
        ]
        runner.spec = runner.spec.model_copy(update={"robots": robots})
        return view

    return action


@router.get(
    "/scene/robots/{name}/joint-weights", tags=["scene"], summary="A robot's joint weights"
)
async def get_joint_weights(name: Name, session: SessionDep) -> JointWeightsView:
    """The joint weights ``Wq`` and locked joints of a robot."""
    return await session.call("joint weights", read_joint_weights(name))


@router.put(
    "/scene/robots/{name}/joint-weights", tags=["scene"], summary="Set a robot's joint weights"
)
async def put_joint_weights(
    name: Name, patch: JointWeightsPatch, session: SessionDep
) -> JointWeightsView:
    """Live: the solver uses the new weights from the next tick on."""
    return await session.call("joint weights", set_joint_weights(name, patch))
