"""The task packages of a project folder and of uploads, as the library's routes show
them: export of the running project's task, the listing of ``packages/``, package details.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

from backend.commands import CommandError
from backend.package_models import PackageInfo, PackageList, PackageProblem, RoleInfo
from backend.session import Session
from studio.project.errors import ProjectError, ProjectValidationError
from studio.project.io import PROJECT_FILE
from studio.project.packages import (
    PACKAGES_FOLDER,
    ROBOT_ROLE,
    Package,
    PackageError,
    package_folder,
    read_package_dir,
    read_package_isolated,
    read_package_zip,
)
from studio.project.schema import ProjectSpec
from studio.project.sync import apply_spec
from studio.project.task_io import export_task
from studio.project.yaml_io import ProjectDocument, dump_yaml

# ================================================================================ export

def relative_message(message: str, project_dir: Path, *also: tuple[str, str]) -> str:
    """``message`` naming files relative to the project folder (clients need not see
    server paths)."""
    message = message.replace(f"{project_dir}/", "").replace(str(project_dir), ".")
    for old, new in also:
        message = message.replace(old, new)
    return message


def running_project_text(spec: ProjectSpec, project_dir: Path) -> str:
    """The running project as the text of its project file (the file's own formatting kept,
    as ``POST /api/project/save`` would write it)."""
    if (project_dir / PROJECT_FILE).is_file():
        try:
            document = ProjectDocument.load(project_dir)
            apply_spec(document, spec)
            return document.dumps()
        except ProjectError:
            pass  # a broken file on disk: write the running project afresh
    return dump_yaml(spec.model_dump(mode="json", exclude_none=True))


def export_task_zip(
    spec: ProjectSpec,
    project_dir: Path,
    address: str,
    version: str,
    description: str | None,
    package_name: str | None,
) -> tuple[str, bytes]:
    """Export task ``address`` of the running project ``spec``: (file name, zip bytes).

    ``export_task`` reads a project file; when the running project differs from the saved
    one (live edits, unsaved changes), it reads a hidden temporary copy of the running one
    placed in the project folder (so that models, skills and packages resolve as usual),
    removed right after.
    """
    text = running_project_text(spec, project_dir)
    saved = project_dir / PROJECT_FILE
    temporary: Path | None = None
    with tempfile.TemporaryDirectory(prefix="itasc-export-") as folder:
        out = Path(folder) / "package.zip"
        try:
            same = saved.is_file() and saved.read_text(encoding="utf-8") == text
            source = project_dir
            if not same:
                handle, name = tempfile.mkstemp(
                    prefix=".itasc-export-", suffix=".yaml", dir=project_dir
                )
                temporary = Path(name)
                with os.fdopen(handle, "w", encoding="utf-8") as stream:
                    stream.write(text)
                source = temporary
            result = export_task(
                source, address, out, version=version, description=description,
                name=package_name,
            )
        except (OSError, UnicodeDecodeError) as error:
            raise CommandError(f"cannot export the task: {error}", code="conflict") from None
        except ProjectValidationError as error:
            also = ((temporary.name, PROJECT_FILE),) if temporary is not None else ()
            raise CommandError(
                "the running project is invalid: "
                + relative_message(str(error), project_dir, *also),
                code="invalid_project",
            ) from None
        except PackageError as error:
            raise CommandError(relative_message(str(error), project_dir), code="invalid",
                               path="path.name") from None
        finally:
            if temporary is not None:
                temporary.unlink(missing_ok=True)
        return f"{result.name}-{result.version}.zip", out.read_bytes()


def known_address(spec: ProjectSpec, session: Session, name: str) -> None:
    """404 for a name that is no VKC or CC of the running project (422 for an imported one)."""
    own = {v.name for v in spec.virtual_kinematic_chains} | {
        c.name for c in spec.constraint_controllers
    }
    if name in own:
        return
    snapshot = session.frame.snapshot
    live = {t.name for t in snapshot.tasks} | set(snapshot.features)
    if name in live or any(t.name == name for t in spec.tasks):
        raise CommandError(
            f"{name!r} comes from an imported task package (under {PACKAGES_FOLDER}/ in the "
            "project folder): share that package instead",
            path="path.name",
        )
    raise CommandError(
        f"no task {name!r}: name a VKC "
        f"({', '.join(v.name for v in spec.virtual_kinematic_chains) or 'none'}) or one of "
        "its CCs",
        code="not_found",
        path="path.name",
    )



def package_info(package: Package, id_: str, source: Literal["project", "upload"],
                  imported_as: Sequence[str] = ()) -> PackageInfo:
    manifest = package.manifest
    vkc = manifest.vkc or {}
    chain = str(vkc.get("chain", "cartesian"))
    vkc_name = str(vkc.get("name", "VKC_{task}"))
    roles = {
        role: RoleInfo(
            description=spec.description,
            end=f"{'start' if vkc.get('o1', 'o1') == role else 'end'} of {vkc_name} ({chain})",
        ) if role != ROBOT_ROLE else RoleInfo(
            description=spec.description, kind="robot",
            end="the robot whose joints the CCs constrain (robot.JOINT)")
        for role, spec in manifest.roles.items()
    }
    readme = package.files.get("README.md", b"").decode("utf-8", errors="replace")
    return PackageInfo(
        id=id_, source=source, name=manifest.name, version=manifest.version,
        description=manifest.description, roles=roles, parameters=package.schema,
        defaults=package.defaults, vkc=manifest.vkc,
        constraint_controllers=manifest.constraint_controllers, fsm=manifest.fsm,
        readme=readme, imported_as=list(imported_as),
    )


def disk_packages(project_dir: Path) -> list[tuple[str, Path]]:
    """``(id, path)`` of the package folders and zips under ``packages/`` (hidden ones and
    links skipped)."""
    folder = project_dir / PACKAGES_FOLDER
    if not folder.is_dir() or folder.is_symlink():
        return []
    found = []
    for path in sorted(folder.iterdir()):
        if path.name.startswith(".") or path.is_symlink():
            continue
        if path.is_dir() or (path.is_file() and path.suffix.lower() == ".zip"):
            found.append((f"{PACKAGES_FOLDER}/{path.name}", path))
    return found


def read_disk_package(path: Path, project_dir: Path) -> Package:
    try:
        return read_package_zip(path) if path.is_file() else read_package_dir(path)
    except PackageError as error:
        raise CommandError(relative_message(str(error), project_dir), path="path.name") from None


def imported_as(spec: ProjectSpec, project_dir: Path, path: Path) -> list[str]:
    names = []
    for task in spec.tasks:
        try:
            if package_folder(task, project_dir) == path.resolve():
                names.append(task.name)
        except PackageError:
            continue
    return names


def list_disk_packages(spec: ProjectSpec, project_dir: Path) -> PackageList:
    result = PackageList(packages=[])
    for id_, path in disk_packages(project_dir):
        try:
            package = read_disk_package(path, project_dir)
        except CommandError as error:
            result.problems.append(PackageProblem(id=id_, message=str(error)))
            continue
        result.packages.append(
            package_info(package, id_, "project", imported_as(spec, project_dir, path))
        )
    return result


def find_disk_package(project_dir: Path, name: str) -> Path:
    for _id, path in disk_packages(project_dir):
        if path.name == name:
            return path
    known = ", ".join(p.name for _, p in disk_packages(project_dir)) or "none"
    raise CommandError(f"no package {name!r} in {PACKAGES_FOLDER}/ (packages: {known})",
                       code="not_found", path="path.name")



def parse_upload(data: bytes, upload_name: str, project_dir: Path) -> Package:
    """The uploaded package, after every safety rule (nothing is written but a temporary
    file outside the project)."""
    try:  # in a worker process with a time and memory limit (studio.project.sandbox)
        return read_package_isolated(data, upload_name)
    except PackageError as error:
        raise CommandError(relative_message(str(error), project_dir), path="body.file") from None


