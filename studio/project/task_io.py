"""Exporting a project's task as a package, and importing a package into a project: the
entry points of ``itasc-studio export-task`` / ``import-task`` and the studio's package
routes (docs/packages.md).

The work is done by :mod:`studio.project.task_export` (a task → a package zip),
:mod:`studio.project.task_import` (a package → a ``tasks:`` entry, checked) and
:mod:`studio.project.task_install` (the disk transaction of an import and its task FSM).
"""

from __future__ import annotations

from studio.project.task_export import ExportResult, export_task
from studio.project.task_import import ImportResult, import_task, parse_assignments
from studio.project.task_install import (
    COMPOSITE_FSM_FILE,
    TASK_FSM_FOLDER,
    FsmInstall,
    plan_fsm,
)

__all__ = [
    "COMPOSITE_FSM_FILE",
    "TASK_FSM_FOLDER",
    "ExportResult",
    "FsmInstall",
    "ImportResult",
    "export_task",
    "import_task",
    "parse_assignments",
    "plan_fsm",
]
