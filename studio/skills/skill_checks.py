"""Validation of an edited skill model: the engine's checks with positions, plus editor checks,
each issue naming the element at fault (machine, state, transition or monitor).

The model is written as the YAML its files would hold (:class:`SkillDocument`, so comments
and the user's layout are those of the files), then read and checked by the engine exactly
as a run would (:func:`studio.skills.files.read_skill_file`,
:func:`studio.skills.levels.check_skills` with the application's names). Each engine
problem has a ``file:line:column``; the element is the innermost state, transition or
monitor of that file starting at or before that line. The editor adds warnings the engine
does not make: a state with no way out (no transition leaves it, its ancestors or the
machine) that is neither ``final`` nor an intended end (``end``, or inside a state marked so).
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from ruamel.yaml.comments import CommentedMap, CommentedSeq

from studio.project.yaml_io import load_yaml_text
from studio.skills.errors import Issue
from studio.skills.files import COMPOSITE_FILE, read_skill_file
from studio.skills.fsm import StateMachine
from studio.skills.levels import SkillNames, check_skills
from studio.skills.skill_document import SkillDocument
from studio.skills.skill_model import MachineModel, SkillModel, StateModel

__all__ = ["ElementRef", "SkillIssue", "check_model", "element_index"]

Severity = Literal["error", "warning"]


@dataclass(frozen=True, slots=True)
class ElementRef:
    """An element of a machine: the machine itself (``state`` and indexes None), a state,
    a transition (``transition`` index within ``state``'s list; the machine's "from
    anywhere" list when ``state`` is None) or a monitor (index)."""

    machine: str
    state: str | None = None
    transition: int | None = None
    monitor: int | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "machine": self.machine,
            "state": self.state,
            "transition": self.transition,
            "monitor": self.monitor,
        }


@dataclass(frozen=True, slots=True)
class SkillIssue:
    """One problem of an edited model, where it is in the file and which element it is."""

    severity: Severity
    message: str
    element: ElementRef
    line: int | None = None
    column: int | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "severity": self.severity,
            "message": self.message,
            "file": self.element.machine,
            "line": self.line,
            "column": self.column,
            "element": self.element.to_dict(),
        }


def element_index(file: str, text: str) -> tuple[list[int], list[ElementRef]]:
    """Start lines (sorted, from 1) of the elements of a skill file's text, and the elements."""
    found: list[tuple[int, int, ElementRef]] = []
    try:
        data, _ = load_yaml_text(text, file)
    except ValueError:
        return [], []
    if not isinstance(data, CommentedMap):
        return [], []
    order = 0

    def add(line: int, ref: ElementRef) -> None:
        nonlocal order
        order += 1
        found.append((line, order, ref))

    def item_line(seq: CommentedSeq, index: int) -> int:
        where = seq.lc.item(index)
        return int(where[0]) + 1

    def transitions(seq: Any, state: str | None) -> None:
        if isinstance(seq, CommentedSeq):
            for j in range(len(seq)):
                add(item_line(seq, j), ElementRef(file, state, transition=j))

    def states(seq: Any) -> None:
        if not isinstance(seq, CommentedSeq):
            return
        for i, item in enumerate(seq):
            if not isinstance(item, CommentedMap):
                continue
            name = item.get("name")
            add(item_line(seq, i), ElementRef(file, str(name) if name is not None else None))
            states(item.get("states"))
            transitions(item.get("transitions"), str(name) if name is not None else None)

    for key in data:
        line = int(data.lc.key(key)[0]) + 1
        add(line, ElementRef(file))
        if key == "states":
            states(data[key])
        elif key == "transitions":
            transitions(data[key], None)
        elif key == "monitors" and isinstance(data[key], CommentedSeq):
            for k in range(len(data[key])):
                add(item_line(data[key], k), ElementRef(file, monitor=k))
    found.sort(key=lambda entry: (entry[0], entry[1]))
    return [line for line, _, _ in found], [ref for _, _, ref in found]


def _locate(issue: Issue, indexes: dict[str, tuple[list[int], list[ElementRef]]]) -> SkillIssue:
    pos = issue.pos
    if pos is None or pos.file not in indexes:
        return SkillIssue("error", issue.message, ElementRef(pos.file if pos else ""))
    lines, refs = indexes[pos.file]
    at = bisect_right(lines, pos.line) - 1
    ref = refs[at] if at >= 0 else ElementRef(pos.file)
    return SkillIssue("error", issue.message, ref, pos.line, pos.column)


def _no_way_out(machine: MachineModel) -> list[SkillIssue]:
    """Warnings: leaf states that no transition leaves (theirs, their ancestors' or the
    machine's "from anywhere" ones) and that are neither final nor intended ends (``end``,
    theirs or an ancestor's)."""
    issues: list[SkillIssue] = []

    def walk(states: list[StateModel], ancestors_leave: bool) -> None:
        for state in states:
            leaves = ancestors_leave or bool(state.transitions) or state.end
            if state.states:
                walk(state.states, leaves)
            elif not leaves and not state.final:
                issues.append(
                    SkillIssue(
                        "warning",
                        f"state {state.name!r} has no way out (no transition leaves it) and "
                        "is neither final nor an intended end: the FSM stays there until the "
                        "run stops (mark it end: true if that is its purpose)",
                        ElementRef(machine.file, state.name),
                    )
                )

    walk(machine.states, bool(machine.transitions))
    return issues


def check_model(
    model: SkillModel,
    directory: Path | None = None,
    names: SkillNames | None = None,
    texts: Mapping[str, str] | None = None,
) -> list[SkillIssue]:
    """Every problem of ``model`` as it would be saved into the skills folder ``directory``
    (``texts``: contents used instead of some of its files', see ``SkillDocument.load``).

    Errors (``severity: error``) are the engine's: a run would refuse these skills. Warnings
    are the editor's. Errors come first, each list in file and line order.
    """
    document = (
        SkillDocument.load(directory, texts) if directory is not None else SkillDocument(Path())
    )
    document.apply(model)
    texts = document.texts()
    indexes = {m.file: element_index(m.file, texts[m.file]) for m in model.machines}
    engine: list[Issue] = []
    composite: StateMachine | None = None
    tasks: list[StateMachine] = []
    for machine in model.machines:
        kind = "composite_task" if machine.file == COMPOSITE_FILE else "task"
        built, found = read_skill_file(machine.file, kind, text=texts[machine.file])
        engine.extend(found)
        if built is None:
            continue
        if kind == "composite_task":
            composite = built
        else:
            tasks.append(built)
    engine.extend(check_skills(composite, tasks, names))
    errors = [_locate(issue, indexes) for issue in dict.fromkeys(engine)]
    errors.sort(key=lambda i: (i.element.machine, i.line or 0, i.column or 0))
    warnings = [w for machine in model.machines for w in _no_way_out(machine)]
    return errors + warnings
