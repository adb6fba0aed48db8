"""The parts of a project that passed the schema, for the cross-reference checks: from a
valid spec, or from a document's data item by item (items with schema errors left out)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from studio.project.schema import (
    CCSpec,
    ObjectFrameSpec,
    ObjectSpec,
    PackageTaskSpec,
    ProjectSpec,
    RobotSpec,
    SolverSpec,
    VKCSpec,
)

M = TypeVar("M", bound=BaseModel)

__all__ = ["Parts"]


@dataclass
class Parts:
    """The parts of a project that passed the schema, with their indices in the file.

    ``undefined`` holds the names of items that failed it (they count as defined).
    """

    robots: list[tuple[int, RobotSpec]] = field(default_factory=list)
    objects: list[tuple[int, ObjectSpec]] = field(default_factory=list)
    object_frames: list[tuple[int, ObjectFrameSpec]] = field(default_factory=list)
    virtual_kinematic_chains: list[tuple[int, VKCSpec]] = field(default_factory=list)
    constraint_controllers: list[tuple[int, CCSpec]] = field(default_factory=list)
    tasks: list[tuple[int, PackageTaskSpec]] = field(default_factory=list)
    solver: SolverSpec | None = None
    invalid_names: dict[str, set[str]] = field(default_factory=dict)

    @classmethod
    def of_spec(cls, spec: ProjectSpec) -> Parts:
        """All parts of a valid spec."""
        return cls(
            robots=list(enumerate(spec.robots)),
            objects=list(enumerate(spec.objects)),
            object_frames=list(enumerate(spec.object_frames)),
            virtual_kinematic_chains=list(enumerate(spec.virtual_kinematic_chains)),
            constraint_controllers=list(enumerate(spec.constraint_controllers)),
            tasks=list(enumerate(spec.tasks)),
            solver=spec.solver,
        )

    @classmethod
    def of_data(cls, data: dict[str, Any]) -> Parts:
        """The valid parts of (plain) data that does not pass the schema as a whole."""
        parts = cls()

        def items(section: str, model: type[M]) -> list[tuple[int, M]]:
            valid: list[tuple[int, M]] = []
            raw = data.get(section)
            if not isinstance(raw, list):
                return valid
            for index, item in enumerate(raw):
                try:
                    valid.append((index, model.model_validate(item)))
                except ValidationError as error:
                    partial = _without_optional_errors(model, item, error)
                    if partial is not None:
                        valid.append((index, partial))
                    elif isinstance(item, dict) and isinstance(item.get("name"), str):
                        parts.invalid_names.setdefault(section, set()).add(item["name"])
            return valid

        parts.robots = items("robots", RobotSpec)
        parts.objects = items("objects", ObjectSpec)
        parts.object_frames = items("object_frames", ObjectFrameSpec)
        parts.virtual_kinematic_chains = items("virtual_kinematic_chains", VKCSpec)
        parts.constraint_controllers = items("constraint_controllers", CCSpec)
        parts.tasks = items("tasks", PackageTaskSpec)
        try:
            parts.solver = SolverSpec.model_validate(data.get("solver", {}))
        except ValidationError:
            parts.solver = None
        return parts


#: Fields whose schema errors still let an item take part in the cross-checks (without
#: them): they hold values, not references to other parts of the project.
_DROPPABLE = frozenset(
    {
        "kp",
        "weights",
        "max_error",
        "priority",
        "active",
        "trajectory",
        "ranges",
        "base",
        "q",
        "offset",
        "motion",
        "uncertainty",
        "initial",
    }
)


def _without_optional_errors(model: type[M], item: Any, error: ValidationError) -> M | None:
    """``item`` validated without its invalid value fields (None: not possible)."""
    if not isinstance(item, dict):
        return None
    fields = {e["loc"][0] for e in error.errors() if e["loc"]}
    if not fields or not fields <= _DROPPABLE or any(not e["loc"] for e in error.errors()):
        return None
    try:
        return model.model_validate({k: v for k, v in item.items() if k not in fields})
    except ValidationError:
        return None


# ================================================================== scene information
