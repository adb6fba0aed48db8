"""The task package format: its files, its manifest (``task.yaml``), its roles and names.

A package holds ``task.yaml`` (the manifest), ``params/defaults.yaml``,
``params/schema.json``, ``fsm/<task>.yaml`` (optional) and ``README.md`` (docs/packages.md).
Its component names are templates of ``{task}``, the name the task gets in the importing
project. Its roles are what the importing project binds: ``o1`` and ``o2``, the object
frames where the VKC starts and ends, and ``robot``, the robot whose joints the CCs
constrain (outputs and ranges written ``robot.JOINT``); the roles a manifest must declare
follow from its content (:func:`package_roles`).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import yaml
from pydantic import BaseModel, ConfigDict, Field

from studio.project.errors import DataPath, ProjectError
from studio.project.schema import CCSpec, VKCSpec

MANIFEST = "task.yaml"
DEFAULTS = "params/defaults.yaml"
PARAMS_SCHEMA = "params/schema.json"
README = "README.md"
PACKAGES_FOLDER = "packages"
#: The roles of a VKC's ends: object frames of the importing project.
ROLES = ("o1", "o2")
#: The role of the robot whose joints the CCs constrain: a robot of the importing project.
ROBOT_ROLE = "robot"
TASK = "{task}"
MAX_ENTRIES = 1000
MAX_UNPACKED_BYTES = 10 * 1024 * 1024
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_VERSION = re.compile(r"^\d+(\.\d+){0,2}$")


class PackageError(ProjectError):
    """A task package is invalid, unsafe, or does not fit the project.

    ``path`` is where in the project's ``tasks:`` entry the problem is (for validation).
    """

    def __init__(self, message: str, path: DataPath = ()) -> None:
        super().__init__(message)
        self.path = path


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class RoleSpec(_Strict):
    """A role of the package: an object frame the importing project binds."""

    description: str = ""


class PackageManifest(_Strict):
    """``task.yaml`` of a task package."""

    format: int = 1
    kind: str = Field(default="task_package", pattern="^task_package$")
    name: str = Field(pattern=r"^[A-Za-z_][A-Za-z0-9_]*$")
    version: str = Field(pattern=r"^\d+(\.\d+){0,2}$")
    description: str = ""
    roles: dict[str, RoleSpec]
    #: None: the CCs constrain the joints of the role ``robot`` only (no VKC)
    vkc: dict[str, Any] | None = None
    constraint_controllers: list[dict[str, Any]] = Field(min_length=1)
    fsm: str | None = None


@dataclass
class Package:
    """A package's files, read and checked (``files``: path → bytes)."""

    manifest: PackageManifest
    defaults: dict[str, Any]
    schema: dict[str, Any]
    files: dict[str, bytes] = field(default_factory=dict)

    @property
    def roles(self) -> tuple[str, ...]:
        """The package's roles in their order (``o1``, ``o2`` and/or ``robot``)."""
        return package_roles(self.manifest)

    @property
    def parameters(self) -> dict[str, dict[str, Any]]:
        """The parameters' JSON Schema entries, by name."""
        properties: dict[str, dict[str, Any]] = self.schema.get("properties", {})
        return properties


def robot_joint(output: str) -> str | None:
    """The joint of a package's ``robot.JOINT`` output (None: not a joint of the role)."""
    head, dot, joint = output.partition(".")
    return joint if dot and head == ROBOT_ROLE and joint else None


def package_roles(manifest: PackageManifest) -> tuple[str, ...]:
    """The roles a manifest's content needs: ``o1``, ``o2`` for a VKC, ``robot`` when a CC
    constrains ``robot.JOINT`` outputs or ranges."""
    joints = any(
        robot_joint(output) is not None
        for cc in manifest.constraint_controllers
        for output in [*(cc.get("outputs") or []), *(cc.get("ranges") or {})]
        if isinstance(output, str)
    )
    return (ROLES if manifest.vkc is not None else ()) + ((ROBOT_ROLE,) if joints else ())


def component_names(vkc: VKCSpec | None, ccs: Sequence[CCSpec]) -> list[str]:
    """The names a task adds to a project: its VKC (if any) and its CCs."""
    return ([vkc.name] if vkc is not None else []) + [cc.name for cc in ccs]


def version_tuple(version: str) -> tuple[int, ...]:
    """``"1.2"`` → ``(1, 2, 0)`` (for comparing package versions)."""
    parts = [int(p) for p in version.split(".")]
    return tuple(parts + [0] * (3 - len(parts)))


def valid_task_name(name: str) -> bool:
    """Whether ``name`` can name an imported task (an identifier)."""
    return bool(_NAME.match(name))


def valid_version(version: str) -> bool:
    """Whether ``version`` is ``MAJOR[.MINOR[.PATCH]]``."""
    return bool(_VERSION.match(version))


def dump_yaml_text(data: Any) -> str:
    """Plain YAML of generated files (block style, key order kept)."""
    text: str = yaml.safe_dump(
        data, sort_keys=False, allow_unicode=True, width=100, default_flow_style=None
    )
    return text
