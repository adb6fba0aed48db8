"""The project sub-commands of ``itasc-studio``: validate, schema, export-task, import-task,
import-lua. ``studio.cli`` registers them through :func:`register`."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from studio.project.errors import ProjectError, ProjectIssue
from studio.project.schema import FORMAT_VERSION, ProjectSpec


def _print_issues(issues: list[ProjectIssue], where: Path) -> None:
    for issue in issues:
        print(issue, file=sys.stderr)
    count = len(issues)
    print(f"error: {count} problem{'s' if count != 1 else ''} in {where}", file=sys.stderr)


def summary(spec: ProjectSpec) -> str:
    """``2 robots, 1 object, ...`` of a valid project."""

    def count(n: int, word: str) -> str:
        return f"{n} {word}{'' if n == 1 else 's'}"

    parts = [
        count(len(spec.robots), "robot"),
        count(len(spec.objects), "object"),
        count(len(spec.object_frames), "object frame"),
        count(len(spec.virtual_kinematic_chains), "VKC"),
        count(len(spec.constraint_controllers), "constraint-controller"),
    ]
    if spec.tasks:
        parts.append(count(len(spec.tasks), "package task"))
    return (
        f"format {spec.format}; "
        + ", ".join(parts)
        + f", solver {spec.solver.name} ({spec.solver.type})"
    )


def command_validate(args: argparse.Namespace) -> int:
    """``itasc-studio validate PROJECT_DIR``."""
    from studio.project.validation import validate_document
    from studio.project.yaml_io import ProjectDocument

    project_dir = Path(args.project)
    doc = ProjectDocument.load(project_dir)
    for message in doc.migrations:
        print(
            f"note: {doc.path}: {message} (in memory; saving the project writes it)",
            file=sys.stderr,
        )
    issues = validate_document(doc, build=True)
    if issues:
        _print_issues(issues, doc.path)
        return 1
    print(f"{project_dir}: valid ({summary(doc.spec)})")
    return 0


def json_schema() -> dict[str, Any]:
    """The JSON Schema of ``project.yaml`` (format :data:`FORMAT_VERSION`)."""
    schema = ProjectSpec.model_json_schema()
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": f"https://itasc-studio.invalid/schema/project-{FORMAT_VERSION}.json",
        **schema,
        "title": f"iTaSC Studio project (format {FORMAT_VERSION})",
    }


def command_schema(args: argparse.Namespace) -> int:
    """``itasc-studio schema``: print the JSON Schema."""
    text = json.dumps(json_schema(), indent=2) + "\n"
    if args.out:
        Path(args.out).write_text(text, encoding="utf-8")
        print(f"schema written to {args.out}")
    else:
        sys.stdout.write(text)
    return 0


def command_export_task(args: argparse.Namespace) -> int:
    """``itasc-studio export-task PROJECT_DIR TASK -o task.zip``."""
    from studio.project.task_io import export_task

    result = export_task(
        Path(args.project),
        args.task,
        Path(args.out),
        version=args.version,
        description=args.description,
        name=args.name,
    )
    fsm = f", task FSM fsm/{result.fsm}" if result.fsm else ""
    print(
        f"task {result.name} {result.version} ({', '.join(result.ccs)}{fsm}) written to "
        f"{result.path}"
    )
    return 0


def command_import_task(args: argparse.Namespace) -> int:
    """``itasc-studio import-task PROJECT_DIR task.zip --as NAME --bind o1=F --bind o2=F``
    (``--bind robot=R`` for a package with the role robot)."""
    from studio.project.task_io import import_task, parse_assignments

    bind = parse_assignments(args.bind, "bind")
    values = parse_assignments(args.set, "set")
    result = import_task(
        Path(args.project), Path(args.package), args.name, bind, values, update=args.update
    )
    verb = (
        f"updated from version {result.updated_from} to"
        if result.updated_from
        else "imported at version"
    )
    print(
        f"task {result.name} {verb} {result.version}: {', '.join(result.components)} "
        f"(package in {result.folder})"
    )
    if result.fsm is not None and result.fsm_status == "removed":
        print(f"task FSM {result.fsm} removed (this version of the package has none)")
    elif result.fsm is not None:
        print(f"task FSM {result.fsm_status} as {result.fsm}")
        if not result.composite:
            print(
                "the project has no composite-task FSM (composite_task.yaml): the task FSM "
                "runs on its own from the start; a composite FSM can sequence it with events"
            )
    return 0


def command_import_lua(args: argparse.Namespace) -> int:
    """``itasc-studio import-lua FILE --robots Robot=panda,Table=table -o DIR``."""
    from studio.project.lua_config import ImportChoices, import_lua_project, parse_mapping

    robots = parse_mapping(args.robots, "--robots")
    segments: dict[str, str] = {}
    for item in args.segment:
        segments.update(parse_mapping(item, "--segment"))
    chains: dict[str, str] = {}
    for item in args.vkc:
        chains.update(parse_mapping(item, "--vkc"))
    choices = ImportChoices(chains=chains, kp=args.kp, active=False if args.inactive else None)
    result = import_lua_project(Path(args.file), robots, Path(args.out), segments=segments,
                                choices=choices, force=args.force)
    print(f"project written to {result.path}")
    if result.assumptions:
        print("assumed (the file does not say; written as comments at the top of the project):")
        for assumption in result.assumptions:
            print(f"  {assumption}")
    return 0


def register(commands: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the project sub-commands to ``itasc-studio``."""
    _register_checks(commands)
    _register_export(commands)
    _register_import(commands)
    _register_lua(commands)


def _register_checks(commands: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """``validate`` and ``schema``."""
    validate = commands.add_parser(
        "validate",
        help="check a project and report all its errors",
        description="Check a project (schema, cross-references, skill files, building it); "
        "print every problem as file:line:column: message (exit 1) or a one-line summary.",
    )
    validate.add_argument("project", metavar="PROJECT_DIR")
    validate.set_defaults(handler=command_validate)

    schema = commands.add_parser(
        "schema",
        help="print the JSON Schema of project.yaml",
        description="Print the JSON Schema of the project format (format 1).",
    )
    schema.add_argument("-o", "--out", metavar="FILE", help="write it to FILE instead")
    schema.set_defaults(handler=command_schema)


def _register_export(commands: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """``export-task``."""
    export = commands.add_parser(
        "export-task",
        help="write a task (a VKC and its CCs) as a task package",
        description="Write the task TASK (a VKC, or one of its CCs: the VKC with all its CCs) "
        "as a task package zip whose object frames are the roles o1 and o2.",
    )
    export.add_argument("project", metavar="PROJECT_DIR")
    export.add_argument("task", metavar="TASK",
                        help="a VKC name, a CC name, or a CC on joints only (its robot "
                        "becomes the role robot)")
    export.add_argument("-o", "--out", required=True, metavar="task.zip")
    export.add_argument("--version", default="1.0.0", help="package version (default 1.0.0)")
    export.add_argument(
        "--name", default=None, help="package name (default: the VKC's name without VKC_)"
    )
    export.add_argument("--description", default=None, help="description (default: the project's)")
    export.set_defaults(handler=command_export_task)


def _register_import(commands: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """``import-task``."""
    imp = commands.add_parser(
        "import-task",
        help="add a task package to a project",
        description="Check a task package, bind its roles to object frames of the project and "
        "add it as a task (packages/NAME/ and a tasks: entry). Nothing in a package is run.",
    )
    imp.add_argument("project", metavar="PROJECT_DIR")
    imp.add_argument("package", metavar="task.zip")
    imp.add_argument(
        "--as", dest="name", required=True, metavar="NAME", help="the task's name in this project"
    )
    imp.add_argument(
        "--bind",
        action="append",
        default=[],
        metavar="ROLE=FRAME",
        help="bind role o1 or o2 to an object frame, role robot to a robot (every role "
        "of the package is needed)",
    )
    imp.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="PARAM=VALUE",
        help="a parameter instead of the package's default",
    )
    imp.add_argument(
        "--update", action="store_true", help="replace the task if it was imported before"
    )
    imp.set_defaults(handler=command_import_task)


def _register_lua(commands: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """``import-lua``."""
    lua = commands.add_parser(
        "import-lua",
        help="turn an iTaSC 2.0 Lua configuration into a project",
        description="Run an iTaSC 2.0 configuration file (itasc_configuration.lua) in a "
        "sandboxed Lua with only the configuration calls, and write a project.",
    )
    lua.add_argument("file", metavar="FILE.lua")
    lua.add_argument(
        "--robots",
        required=True,
        metavar="NAME=MODEL,...",
        help="model of each robot component, e.g. Robot=panda,Table=table",
    )
    lua.add_argument(
        "--segment",
        action="append",
        default=[],
        metavar="BODY.SEG=SEGMENT",
        help="map a segment name of the file to one of the model, e.g. Robot.ee=panda_hand",
    )
    lua.add_argument("--vkc", action="append", default=[], metavar="NAME=CHAIN",
                     help="the chain of a VKC (default cartesian), e.g. VKC_Line=cartesian")
    lua.add_argument("--kp", type=float, default=None, metavar="GAIN",
                     help="feedback gain of every CC [1/s] (default 10)")
    lua.add_argument("--inactive", action="store_true",
                     help="CCs start inactive (default: active from the start)")
    lua.add_argument("-o", "--out", required=True, metavar="DIR", help="project folder to write")
    lua.add_argument("--force", action="store_true", help="overwrite an existing project.yaml")
    lua.set_defaults(handler=command_import_lua)


__all__ = ["ProjectError", "register"]
