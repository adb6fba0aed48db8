"""Skill files (YAML): loading with positions, and validation that reports every problem.

A skill set lives in a folder (``<project>/skills/``)::

    skills/composite_task.yaml      the composite-task FSM (iTaSC Running sub-states)
    skills/tasks/<task>.yaml        one running FSM per task (task Running sub-states)

The format is described in ``docs/skills.md``. Files are read with PyYAML's node API
(``yaml.compose``) so that every problem is reported as ``file:line:column``; problems are
collected over all files and raised together as one :class:`SkillFileError`. Nothing in a
file is ever evaluated as Python: conditions go through :mod:`studio.skills.expressions`,
actions are the vocabulary of :mod:`studio.skills.actions`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from studio.skills.context import SkillContext
from studio.skills.errors import Issue, SkillFileError, SourcePos
from studio.skills.file_reader import (
    ACTION_FIELDS,
    FILE_KEYS,
    LIFECYCLE_KEYS,
    REQUIRED_FIELDS,
    SkillFileReader,
)
from studio.skills.fsm import StateMachine
from studio.skills.levels import SkillNames, Supervisor, check_skills

__all__ = [
    "ACTION_FIELDS",
    "COMPOSITE_FILE",
    "REQUIRED_FIELDS",
    "TASKS_DIR",
    "SkillSet",
    "load_skills",
    "read_skill_file",
]

COMPOSITE_FILE = "composite_task.yaml"
TASKS_DIR = "tasks"
FORMAT = 1

def read_skill_file(
    path: str | Path, kind: str, *, text: str | None = None, name: str | None = None
) -> tuple[StateMachine | None, list[Issue]]:
    """Read one skill file (``kind`` ``composite_task`` or ``task``); problems are returned,
    not raised (structure only: use :func:`load_skills` for the whole check)."""
    file = str(path)
    reader = SkillFileReader(file)
    if text is None:
        try:
            text = Path(path).read_text(encoding="utf-8")
        except OSError as error:
            return None, [Issue(f"cannot read the file: {error.strerror}", SourcePos(file, 1, 1))]
    try:
        document = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as error:
        mark = error.problem_mark or error.context_mark
        at = SourcePos(file, mark.line + 1, mark.column + 1) if mark else SourcePos(file, 1, 1)
        return None, [Issue(f"YAML syntax: {error.problem or error}", at)]
    if document is None:
        return None, [Issue("the file is empty", SourcePos(file, 1, 1))]
    fields = reader.mapping(document, "skill file", FILE_KEYS, ["format", "states"])
    if fields is None:
        return None, reader.issues
    if "format" in fields:
        version = reader.value(fields["format"][1])
        if version != FORMAT:
            reader.problem(
                f"unsupported format {version!r} (this studio reads {FORMAT})", fields["format"][1]
            )
    if "kind" in fields:
        declared = reader.string(fields["kind"][1], "kind")
        if declared is not None and declared != kind:
            reader.problem(
                f"kind must be {kind!r} for this file, got {declared!r}", fields["kind"][1]
            )
    machine_name = name or Path(file).stem
    if "name" in fields:
        machine_name = reader.string(fields["name"][1], "name") or machine_name
    task = None
    if "task" in fields:
        if kind != "task":
            reader.problem(
                "task: belongs in task files (skills/tasks/<task>.yaml)", fields["task"][0]
            )
        task = reader.string(fields["task"][1], "task")
    machine = StateMachine(machine_name, task=task)
    machine.pos = reader.pos(document)
    if "events" in fields:
        events = reader.mapping(fields["events"][1], "events", {"external", "priority"})
        for key, target in (
            ("external", machine.external_events),
            ("priority", machine.priority_events),
        ):
            if events is not None and key in events:
                for entry in reader.sequence(events[key][1], f"events: {key}"):
                    event = reader.string(entry, f"{key} event")
                    if event is not None:
                        target.add(event)
                        machine.external_pos.setdefault(event, reader.pos(entry))
    if "states" in fields:
        reader.states(machine.root, fields["states"][1])
    if "initial" in fields:
        machine.root.initial = reader.string(fields["initial"][1], "initial")
        machine.root.initial_pos = reader.pos(fields["initial"][1])
    if "transitions" in fields:
        reader.transitions(machine.root, fields["transitions"][1])
    if "monitors" in fields:
        reader.monitors(machine, fields["monitors"][1])
    if "lifecycle" in fields:
        lifecycle = reader.mapping(fields["lifecycle"][1], "lifecycle", set(LIFECYCLE_KEYS))
        for key, (_, value) in (lifecycle or {}).items():
            machine.lifecycle_actions[key] = reader.actions(value, f"lifecycle {key}")
    return machine, reader.issues


@dataclass
class SkillSet:
    """The FSMs of a skill folder: the composite task and the task running FSMs."""

    composite: StateMachine | None = None
    tasks: list[StateMachine] = field(default_factory=list)
    files: list[str] = field(default_factory=list)

    def supervisor(self, context: SkillContext, names: SkillNames | None = None) -> Supervisor:
        """A :class:`Supervisor` running these skills on ``context``."""
        return Supervisor(context, self.composite, self.tasks, names)


def load_skills(
    directory: str | Path | None = None,
    *,
    composite: str | Path | None = None,
    tasks: Sequence[str | Path] = (),
    names: SkillNames | None = None,
    texts: Mapping[str, str] | None = None,
) -> SkillSet:
    """Load and validate a skill set: ``directory`` (``composite_task.yaml`` and
    ``tasks/*.yaml``) or explicit files. Raises :class:`SkillFileError` with every problem.

    ``texts`` replaces the contents of some files of ``directory`` (by path relative to it,
    e.g. ``tasks/x.yaml``) without writing them; positions still name the files."""
    overrides = dict(texts or {})
    composite_path = Path(composite) if composite is not None else None
    task_paths = [Path(p) for p in tasks]
    if directory is not None:
        folder = Path(directory)
        if composite_path is None and (folder / COMPOSITE_FILE).is_file():
            composite_path = folder / COMPOSITE_FILE
        if not task_paths and (folder / TASKS_DIR).is_dir():
            task_paths = sorted((folder / TASKS_DIR).glob("*.yaml"))
    issues: list[Issue] = []
    skills = SkillSet()
    def text_of(path: Path) -> str | None:
        if directory is None or not overrides:
            return None
        try:
            relative = path.relative_to(Path(directory)).as_posix()
        except ValueError:
            return None
        return overrides.get(relative)

    if composite_path is not None:
        machine, found = read_skill_file(
            composite_path, "composite_task", text=text_of(composite_path)
        )
        issues.extend(found)
        skills.composite = machine
        skills.files.append(str(composite_path))
    for path in task_paths:
        machine, found = read_skill_file(path, "task", text=text_of(path))
        issues.extend(found)
        if machine is not None:
            skills.tasks.append(machine)
        skills.files.append(str(path))
    issues.extend(check_skills(skills.composite, skills.tasks, names))
    if issues:
        raise SkillFileError(_sorted(issues))
    return skills


def _sorted(issues: list[Issue]) -> list[Issue]:
    """Issues by file and position (those without a position last), duplicates removed."""
    unique = list(dict.fromkeys(issues))
    return sorted(
        unique,
        key=lambda i: (
            i.pos is None,
            *((i.pos.file, i.pos.line, i.pos.column) if i.pos else ("", 0, 0)),
        ),
    )
