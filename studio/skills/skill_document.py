"""Lossless editing of a skill folder: read its files as a :class:`SkillModel`, write an
edited model back keeping the user's comments, key order and flow or block style.

Every file is loaded with ruamel.yaml's round-trip mode (as ``project.yaml`` is, see
:mod:`studio.project.yaml_io`). :meth:`SkillDocument.apply` changes the loaded data only
where the model differs: states are matched by name, transitions, actions and monitors by
position; an element equal to the model is left as it was written (``activate: CC_x`` stays
a scalar, ``{after: 6.0, target: B}`` stays on its line). New elements get the style of the
examples in ``docs/skills.md`` (flow transitions and parameters, block states). A model
machine whose file does not exist yet becomes a new file (a new task FSM).
:meth:`SkillDocument.save` writes the changed files atomically (the previous version kept
as ``<file>.bak``) after checking that every written text reads back as the model.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from ruamel.yaml.comments import CommentedMap, CommentedSeq
from ruamel.yaml.error import YAMLError
from ruamel.yaml.scalarstring import SingleQuotedScalarString

from studio.project.files import atomic_write_text
from studio.project.yaml_io import INDENTATIONS, dump_yaml, load_yaml_text, to_plain
from studio.skills.errors import Issue, SkillError, SourcePos
from studio.skills.files import COMPOSITE_FILE, TASKS_DIR
from studio.skills.skill_model import (
    MachineKind,
    MachineModel,
    SkillModel,
    action_from_data,
    action_to_data,
    machine_from_data,
    machine_to_data,
)

__all__ = ["SkillDocument", "SkillFile"]

#: Keys of a skill file the model owns, in the order new keys are written.
_MACHINE_KEYS = ("name", "task", "events", "initial", "states", "transitions", "monitors")
_STATE_KEYS = ("name", "initial", "final", "end", "entry", "exit", "do", "states", "transitions")
_TRANSITION_KEYS = ("event", "when_all", "after", "guard", "target", "actions")
_MONITOR_KEYS = ("name", "when", "raise", "state")


@dataclass
class SkillFile:
    """One skill file: its path relative to the skills folder and its round-trip data."""

    file: str
    kind: MachineKind
    data: CommentedMap
    text: str | None
    indentation: tuple[int, int, int] = INDENTATIONS[0]
    #: the data was changed by :meth:`SkillDocument.apply` (or the file is new)
    dirty: bool = False

    def dumps(self) -> str:
        """The file's text as it would be written now (the text as read while unchanged:
        ruamel may wrap long flow lists differently from the user)."""
        if not self.dirty and self.text is not None:
            return self.text
        return dump_yaml(self.data, self.indentation)


class SkillDocument:
    """The skill files of one folder, loaded for lossless editing.

    Attributes:
        directory: the skills folder (``PROJECT_DIR/skills``).
        files: the loaded files by relative path (``composite_task.yaml``, ``tasks/x.yaml``).
        issues: files that could not be read (YAML syntax, not a mapping), with positions;
            they are not in :attr:`files` and :meth:`save` leaves them alone.
    """

    def __init__(self, directory: Path, texts: Mapping[str, str] | None = None) -> None:
        self.directory = directory
        self.files: dict[str, SkillFile] = {}
        self.issues: list[Issue] = []
        self._texts: dict[str, str] = dict(texts or {})

    @classmethod
    def load(cls, directory: Path, texts: Mapping[str, str] | None = None) -> SkillDocument:
        """Read ``composite_task.yaml`` and ``tasks/*.yaml`` of ``directory`` (may not exist).

        ``texts`` replaces some files' contents (by relative path; e.g. references renamed
        but not saved yet): they are edited as if read, and :meth:`save` writes them when
        the model changes them."""
        document = cls(directory, texts)
        paths: list[tuple[str, MachineKind]] = []
        if (directory / COMPOSITE_FILE).is_file():
            paths.append((COMPOSITE_FILE, "composite_task"))
        if (directory / TASKS_DIR).is_dir():
            paths.extend(
                (f"{TASKS_DIR}/{p.name}", "task")
                for p in sorted((directory / TASKS_DIR).glob("*.yaml"))
            )
        for file, kind in paths:
            document.read_file(file, kind)
        return document

    def read_file(self, file: str, kind: MachineKind) -> None:
        """Read ``file`` (relative to the skills folder) as a machine of ``kind``."""
        try:
            text = self._texts.get(file)
            if text is None:
                text = (self.directory / file).read_text(encoding="utf-8")
        except OSError as error:
            message = f"cannot read the file: {error.strerror}"
            self.issues.append(Issue(message, SourcePos(file, 1, 1)))
            return
        try:
            data, indentation = load_yaml_text(text, file)
        except (ValueError, YAMLError) as error:
            issues = getattr(error, "issues", None)
            if issues:
                for issue in issues:
                    self.issues.append(
                        Issue(issue.message, SourcePos(file, issue.line, issue.column))
                    )
            else:
                self.issues.append(Issue(f"not valid YAML: {error}", SourcePos(file, 1, 1)))
            return
        if data is None:
            data = CommentedMap()
        if not isinstance(data, CommentedMap):
            message = "the file must hold a mapping (states: ...)"
            self.issues.append(Issue(message, SourcePos(file, 1, 1)))
            return
        self.files[file] = SkillFile(file, kind, data, text, indentation)

    # ----------------------------------------------------------------------------- model
    def model(self) -> SkillModel:
        """The loaded files as a model: the composite-task FSM first, then the task FSMs."""
        return SkillModel(
            machines=[
                machine_from_data(f.file, f.kind, to_plain(f.data)) for f in self.files.values()
            ]
        )

    def apply(self, model: SkillModel) -> None:
        """Change the loaded data to ``model`` (only where it differs); new machines become
        new files. Files of machines not in the model are left as they are.

        Raises:
            SkillError: two machines of the model share a file, or a machine's kind does not
                fit its file (``composite_task.yaml`` holds the composite task).
        """
        seen: set[str] = set()
        for machine in model.machines:
            if machine.file in seen:
                raise SkillError(f"two machines are written to {machine.file}")
            seen.add(machine.file)
            expected: MachineKind = "composite_task" if machine.file == COMPOSITE_FILE else "task"
            if machine.kind != expected:
                raise SkillError(f"{machine.file} holds a {expected} FSM, not a {machine.kind}")
            existing = self.files.get(machine.file)
            if existing is None:
                data = _fresh(machine_to_data(machine))
                assert isinstance(data, CommentedMap)
                self.files[machine.file] = SkillFile(
                    machine.file, machine.kind, data, None, dirty=True
                )
                continue
            now = machine_from_data(existing.file, existing.kind, to_plain(existing.data))
            if machine_to_data(now) != machine_to_data(machine):
                _sync_machine(existing.data, machine)
                existing.dirty = True

    def texts(self) -> dict[str, str]:
        """Every loaded file's text as it would be written now."""
        return {file: f.dumps() for file, f in self.files.items()}

    def save(self, model: SkillModel | None = None) -> list[Path]:
        """Write the changed files (after :meth:`apply` of ``model`` when given).

        Each text is read back first; it must give the model's machine again, or nothing is
        written (a bug of the writer must never lose a user's file).

        Returns:
            The paths written.

        Raises:
            SkillError: a text would not read back as its machine.
        """
        if model is not None:
            self.apply(model)
        wanted = {m.file: m for m in model.machines} if model is not None else {}
        pending: list[tuple[Path, str]] = []
        for file, skill_file in self.files.items():
            text = skill_file.dumps()
            if not skill_file.dirty or text == skill_file.text:
                continue
            data, _ = load_yaml_text(text, file)
            back = machine_from_data(file, skill_file.kind, to_plain(data))
            machine = wanted.get(file)
            if machine is not None and machine_to_data(back) != machine_to_data(machine):
                raise SkillError(f"{file}: the written file would not read back as the model")
            pending.append((self.directory / file, text))
        written: list[Path] = []
        for path, text in pending:
            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(path, text, backup=path.exists())
            written.append(path)
        for skill_file in self.files.values():
            if skill_file.dirty:
                skill_file.text = skill_file.dumps()
                skill_file.dirty = False
        return written


# ---------------------------------------------------------------------------- syncing
def _same(old: Any, new: Any) -> bool:
    return bool(to_plain(old) == new)


def _fresh(value: Any) -> Any:
    """Round-trip data for new content: flow style for parameters, transitions and short
    lists; block style for states, monitors, files and one-key actions (``- send: e_x``)."""
    if isinstance(value, dict):
        node = CommentedMap()
        for key, item in value.items():
            node[key] = _fresh(item)
        flat = all(_is_flat(v) for v in value.values())
        if flat and "name" not in value and len(value) > 1:
            node.fa.set_flow_style()
        else:
            node.fa.set_block_style()
        return node
    if isinstance(value, list):
        seq = CommentedSeq(_fresh(item) for item in value)
        if _is_flat(value):
            seq.fa.set_flow_style()
        else:
            seq.fa.set_block_style()
        return seq
    if isinstance(value, str) and _read_as_other(value):
        return SingleQuotedScalarString(value)
    return value


def _read_as_other(text: str) -> bool:
    """Whether the engine's reader (PyYAML, YAML 1.1) would not read ``text`` plain as this
    string: ``Off``, ``yes``, ``1.5``, ``null``, ``e: x`` need quotes."""
    try:
        return bool(yaml.safe_load(text) != text)
    except yaml.YAMLError:
        return True


def _is_flat(value: Any) -> bool:
    """A scalar, or a list (of lists) of scalars, or a small mapping of those."""
    if isinstance(value, list):
        return all(_is_flat(v) and not isinstance(v, dict) for v in value)
    if isinstance(value, dict):
        return all(not isinstance(v, dict | list) or _is_flat(v) for v in value.values()) and len(
            value
        ) <= 6
    return True


def _sync_map(
    old: CommentedMap,
    new: dict[str, Any],
    order: Sequence[str],
    sync: Callable[[str, Any, Any], Any] | None = None,
) -> None:
    """Make the keys of ``order`` in ``old`` those of ``new``; other keys stay untouched."""
    for key in order:
        if key in old and key not in new:
            del old[key]
    for key in order:
        if key not in new:
            continue
        value = new[key]
        if key in old:
            if not _same(old[key], value):
                old[key] = sync(key, old[key], value) if sync is not None else _fresh(value)
            continue
        before = [k for k in order[: order.index(key)] if k in old]
        position = list(old.keys()).index(before[-1]) + 1 if before else 0
        old.insert(position, key, _fresh(value))


def _sync_list(
    old: Any,
    new: list[Any],
    item: Callable[[Any, Any], Any],
    key: Callable[[Any], Any] | None = None,
) -> Any:
    """``old`` (a sequence) changed into ``new``: items matched by ``key`` (or position) are
    synced in place by ``item(old_item, new_item)``; the rest are removed or added."""
    if not isinstance(old, CommentedSeq):
        return _fresh(new)
    if key is not None:
        wanted = [key(n) for n in new]
        _rename_unmatched(old, wanted)
        for index in reversed(range(len(old))):
            if _name_of(old[index]) not in wanted:
                del old[index]
        for index, value in enumerate(new):
            names = [_name_of(o) for o in old]
            if index < len(old) and names[index] == wanted[index]:
                old[index] = item(old[index], value)
            elif wanted[index] in names[index:]:
                moved = old.pop(names.index(wanted[index], index))
                old.insert(index, item(moved, value))
            else:
                old.insert(index, _fresh(value))
        return old
    while len(old) > len(new):
        del old[len(old) - 1]
    for index, value in enumerate(new):
        if index < len(old):
            old[index] = item(old[index], value)
        else:
            old.append(_fresh(value))
    return old


def _name_of(item: Any) -> Any:
    return item.get("name") if isinstance(item, CommentedMap) else None


def _rename_unmatched(old: CommentedSeq, wanted: list[Any]) -> None:
    """Old items whose name is no longer wanted, paired in order with wanted names that are
    not there yet, are renames: the item keeps its place and comments, with the new name."""
    present = [_name_of(o) for o in old]
    gone = [i for i, name in enumerate(present) if name not in wanted]
    new_names = [name for name in wanted if name not in present]
    for index, name in zip(gone, new_names, strict=False):
        old[index]["name"] = _fresh(name)


def _sync_actions(old: Any, new: list[dict[str, Any]]) -> Any:
    def one(old_item: Any, new_item: Any) -> Any:
        plain = to_plain(old_item)
        if action_to_data(action_from_data(plain)) == new_item:
            return old_item  # the same action, written the user's way
        (kind, args), *_ = new_item.items()
        if (
            isinstance(old_item, CommentedMap)
            and len(old_item) == 1
            and isinstance(old_item.get(kind), CommentedMap)
            and isinstance(args, dict)
        ):
            _sync_map(old_item[kind], args, list(dict.fromkeys([*old_item[kind], *args])))
            return old_item
        return _fresh(new_item)

    return _sync_list(old, new, one)


def _sync_transitions(old: Any, new: list[dict[str, Any]]) -> Any:
    def one(old_item: Any, new_item: Any) -> Any:
        if not isinstance(old_item, CommentedMap):
            return _fresh(new_item)
        _sync_map(old_item, new_item, _TRANSITION_KEYS, _sync_nested)
        return old_item

    return _sync_list(old, new, one)


def _sync_nested(key: str, old: Any, new: Any) -> Any:
    if key in ("entry", "exit", "do", "actions"):
        return _sync_actions(old, new)
    if key == "transitions":
        return _sync_transitions(old, new)
    if key == "states":
        return _sync_states(old, new)
    return _fresh(new)


def _sync_states(old: Any, new: list[dict[str, Any]]) -> Any:
    def one(old_item: Any, new_item: Any) -> Any:
        if not isinstance(old_item, CommentedMap):
            return _fresh(new_item)
        _sync_map(old_item, new_item, _STATE_KEYS, _sync_nested)
        return old_item

    return _sync_list(old, new, one, key=lambda state: state.get("name"))


def _sync_monitors(old: Any, new: list[dict[str, Any]]) -> Any:
    def one(old_item: Any, new_item: Any) -> Any:
        if not isinstance(old_item, CommentedMap):
            return _fresh(new_item)
        _sync_map(old_item, new_item, _MONITOR_KEYS)
        return old_item

    return _sync_list(old, new, one)


def _sync_machine(data: CommentedMap, machine: MachineModel) -> None:
    new = machine_to_data(machine)
    new.pop("format", None)
    new.pop("kind", None)

    def nested(key: str, old: Any, value: Any) -> Any:
        if key == "states":
            return _sync_states(old, value)
        if key == "transitions":
            return _sync_transitions(old, value)
        if key == "monitors":
            return _sync_monitors(old, value)
        if key == "events" and isinstance(old, CommentedMap):
            _sync_map(old, value, ("external", "priority"))
            return old
        return _fresh(value)

    _sync_map(data, new, _MACHINE_KEYS, nested)
