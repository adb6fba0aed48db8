"""Bodies of the library's package routes (pydantic, with examples)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field

from studio.project.schema import CCSpec, PackageTaskSpec, VKCSpec

PACKAGE_FILE_PATTERN = r"^[A-Za-z0-9_][A-Za-z0-9_.\-]*$"


class RoleInfo(BaseModel):
    """A role of a package: the object frame (or robot) of the importing project it binds
    to."""

    description: str = Field(examples=["object frame where the VKC starts"])
    kind: Literal["object_frame", "robot"] = Field(
        default="object_frame",
        description="what the role is bound to: an object frame (o1, o2) or a robot (robot)",
    )
    end: str = Field(examples=["o1 of VKC_{task} (cartesian)"],
                     description="where the role sits in the package's VKC")


class PackageInfo(BaseModel):
    """A task package as the library shows it: read and checked, not imported."""

    id: str = Field(examples=["packages/Line"],
                    description="where it is: a folder or zip under the project's packages/, "
                    "or 'upload'")
    source: Literal["project", "upload"] = Field(
        description="project: on disk in the project folder; upload: sent by the client"
    )
    name: str = Field(examples=["TraceLine"])
    version: str = Field(examples=["1.0.0"])
    description: str = ""
    roles: dict[str, RoleInfo]
    parameters: dict[str, Any] = Field(
        description="params/schema.json: the JSON Schema of the parameters (type, default, "
        "minimum, maximum, description, x-unit, x-target)"
    )
    defaults: dict[str, Any] = Field(description="params/defaults.yaml")
    vkc: dict[str, Any] | None = Field(
        description="the VKC, names as templates ({task}); null: CCs on the joints of the "
        "role robot only")
    constraint_controllers: list[dict[str, Any]] = Field(
        description="the CCs, names as templates ({task})"
    )
    fsm: str | None = Field(default=None, examples=["fsm/trace.yaml"],
                            description="the task FSM template, if any")
    readme: str = ""
    imported_as: list[str] = Field(
        default_factory=list, description="tasks of the running project that use this folder"
    )


class PackageProblem(BaseModel):
    """A package on disk that cannot be read (shown, not hidden)."""

    id: str
    message: str


class PackageList(BaseModel):
    """The packages of the project folder."""

    packages: list[PackageInfo]
    problems: list[PackageProblem] = Field(default_factory=list)


class FieldProblem(BaseModel):
    """One problem of an import, at its field."""

    path: str = Field(examples=["body.bind.o2", "body.set.kp", "body.as_name"])
    message: str


class ImportPreview(BaseModel):
    """What an import would add to the project."""

    entry: PackageTaskSpec
    updated_from: str | None = None
    vkc: VKCSpec | None
    constraint_controllers: list[CCSpec]
    fsm: str | None = Field(default=None, examples=["skills/tasks/Line.yaml"],
                            description="where the task FSM would be installed")
    files: list[str] = Field(description="files written or changed in the project folder")


class ImportCheck(BaseModel):
    """The dry run of an import: every problem at its field, or what would be added."""

    valid: bool
    errors: list[FieldProblem] = Field(default_factory=list)
    preview: ImportPreview | None = None


