"""Lossless (round-trip) editing of YAML files, and positions of their values.

:class:`ProjectDocument` loads ``project.yaml`` with ruamel.yaml's round-trip mode: saving
it again writes back exactly what was read, except the values that were changed through
:meth:`ProjectDocument.set` (comments, key order, flow or block style, quoting and number
spelling survive). :func:`position` maps a data path such as
``("constraint_controllers", 0, "kp")`` to the line and column of that value, which is how
every validation error gets its ``file:line:column``.
"""

from __future__ import annotations

import io
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ruamel.yaml import YAML
from ruamel.yaml.comments import CommentedMap, CommentedSeq
from ruamel.yaml.error import MarkedYAMLError

from studio.project.errors import DataPath, ProjectError, ProjectIssue, ProjectValidationError
from studio.project.files import atomic_write_text, remove_stale_temporaries
from studio.project.limits import (
    RUAMEL_LOAD_ERRORS,
    DataLimitError,
    check_yaml_text,
    guard_ruamel,
    reader_problem,
)
from studio.project.migrations import MigrationError, migrate
from studio.project.paths import PROJECT_FILE as PROJECT_FILE
from studio.project.schema import ProjectSpec
from studio.project.schema_check import spec_of_document
from studio.project.text_edit import append_block, append_item, splice_value

#: Indentations tried, in order, to reproduce a file exactly: (mapping, sequence, offset).
INDENTATIONS: tuple[tuple[int, int, int], ...] = (
    (2, 4, 2),
    (2, 2, 0),
    (4, 4, 2),
    (4, 6, 4),
    (4, 4, 0),
)
#: Largest text whose indentation is probed by dumping it again (each try costs a parse) [B].
INDENT_PROBE_BYTES = 64 << 10
#: characters of a project file re-parsed for edits made in its text, at most, between two
#: reads or saves (ruamel parses some 40-100 kB/s here: about a second or two; 30-50 edits of
#: a usual project, a few of a 1000-CC one): the edits past it go to the parsed data
TEXT_EDIT_BUDGET_CHARS = 100_000


def make_yaml(indentation: tuple[int, int, int] = INDENTATIONS[0]) -> YAML:
    """A round-trip YAML instance that rewraps nothing, reading within the budgets of
    :mod:`studio.project.limits` (aliases, expanded size, depth, long numbers)."""
    yaml = guard_ruamel(YAML(typ="rt"))
    yaml.preserve_quotes = True
    yaml.width = 4096
    mapping, sequence, offset = indentation
    yaml.indent(mapping=mapping, sequence=sequence, offset=offset)
    return yaml


def dump_yaml(data: Any, indentation: tuple[int, int, int] = INDENTATIONS[0]) -> str:
    """YAML text of round-trip (or plain) data."""
    stream = io.StringIO()
    make_yaml(indentation).dump(data, stream)
    return stream.getvalue()


def syntax_issue(file: str, error: MarkedYAMLError) -> ProjectIssue:
    """A YAML syntax error (or duplicate key) as an issue at its position."""
    mark = error.problem_mark or error.context_mark
    problem = error.problem or "invalid YAML"
    context = f" ({error.context})" if error.context and error.problem else ""
    line, column = (mark.line + 1, mark.column + 1) if mark is not None else (1, 1)
    message = f"not valid YAML: {problem}{context}".replace("\n", " ")
    duplicate = re.match(r'found duplicate key "(.*?)" with value', problem)
    if duplicate:
        message = f"duplicate key {duplicate.group(1)!r} (a key may appear once per mapping)"
    return ProjectIssue(file, message, (), line, column)


def load_yaml_text(text: str, file: str) -> tuple[Any, tuple[int, int, int]]:
    """Parse ``text`` round-trip; returns the data and the indentation that reproduces it.

    Raises:
        ProjectValidationError: a syntax error, a duplicate key or a budget exceeded (with
            its position), a character YAML does not allow (a NUL byte), a text above
            :data:`~studio.project.limits.MAX_TEXT_BYTES`.
    """
    try:
        check_yaml_text(text, file)
    except DataLimitError as error:
        message = str(error).removeprefix(f"{file}: ")
        raise ProjectValidationError([ProjectIssue(file, message, (), 1, 1)]) from None
    try:
        data = make_yaml().load(text)
    except MarkedYAMLError as error:
        raise ProjectValidationError([syntax_issue(file, error)]) from None
    except RUAMEL_LOAD_ERRORS as error:
        line, column, message = reader_problem(text, error)
        issue = ProjectIssue(file, f"not valid YAML: {message}", (), line, column)
        raise ProjectValidationError([issue]) from None
    for indentation in INDENTATIONS if len(text) <= INDENT_PROBE_BYTES else ():
        try:
            if dump_yaml(data, indentation) == text:
                return data, indentation
        except Exception:  # pragma: no cover - a dump failure only means "not this one"
            continue
    return data, INDENTATIONS[0]


def to_plain(value: Any) -> Any:
    """Round-trip data as plain Python (dict, list, str, int, float, bool, None)."""
    if isinstance(value, Mapping):
        return {str(key): to_plain(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [to_plain(item) for item in value]
    if isinstance(value, bool):
        return bool(value)
    if isinstance(value, int):
        return int(value)
    if isinstance(value, float):
        return float(value)
    if isinstance(value, str):
        return str(value)
    return value


def position(root: Any, path: Sequence[str | int], *, key: bool = False) -> tuple[int, int]:
    """Line and column (from 1) of the value at ``path``, or of the deepest part that exists.

    With ``key=True`` the position of the last mapping key is given instead of its value
    (for "unknown key" errors).
    """
    line, column = 1, 1
    node = root
    if isinstance(node, CommentedMap | CommentedSeq):
        line, column = node.lc.line + 1, node.lc.col + 1
    for index, part in enumerate(path):
        last = index == len(path) - 1
        if isinstance(node, CommentedMap) and isinstance(part, str) and part in node:
            where = node.lc.key(part) if (key and last) else node.lc.value(part)
            if where is not None and where[0] is not None:
                line, column = where[0] + 1, where[1] + 1
            node = node[part]
        elif (
            isinstance(node, CommentedSeq)
            and isinstance(part, int)
            and not isinstance(part, bool)
            and 0 <= part < len(node)
        ):
            where = node.lc.item(part)
            if where is not None and where[0] is not None:
                line, column = where[0] + 1, where[1] + 1
            node = node[part]
        else:
            break
    return line, column


def resolved_path(root: Any, path: Sequence[str | int]) -> DataPath:
    """The longest prefix of ``path`` that exists in ``root``."""
    node: Any = root
    done: list[str | int] = []
    for part in path:
        in_mapping = isinstance(node, Mapping) and isinstance(part, str) and part in node
        in_list = isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node)
        if not (in_mapping or in_list):
            break
        node = node[part]
        done.append(part)
    return tuple(done)


def project_file(project_dir: Path) -> Path:
    """``PROJECT_DIR/project.yaml`` (a path to the file itself is accepted too)."""
    if project_dir.is_file():
        return project_dir
    return project_dir / PROJECT_FILE


class ProjectDocument:
    """A project file loaded for lossless editing.

    ``ProjectDocument.load(dir)`` reads and upgrades it (migrations are in memory until the
    next save), ``spec`` validates it, ``set(path, value)`` edits one value, ``save()``
    writes it atomically and keeps the previous version as ``project.yaml.bak``.

    Attributes:
        path: the project file.
        text: its text as read.
        data: the round-trip data (ruamel ``CommentedMap``); edit it through :meth:`set`.
        migrations: messages of the format upgrades applied on load (empty: none).
    """

    def __init__(self, path: Path, text: str) -> None:
        self.path = path
        self.text = text
        file = str(path)
        data, self._indentation = load_yaml_text(text, file)
        if not isinstance(data, CommentedMap):
            raise ProjectValidationError(
                [ProjectIssue(file, "the file must hold a mapping (name:, robots:, ...)", (), 1, 1)]
            )
        self.data: CommentedMap = data
        try:
            self.migrations = migrate(data)
        except MigrationError as error:
            raise ProjectValidationError(
                [ProjectIssue(file, str(error), ("format",), *position(data, ("format",)))]
            ) from None
        #: the current content as text while all edits were made in the text (None: dump)
        self._text: str | None = None if self.migrations else text
        #: characters re-parsed for edits made in the text since the document was read
        self._reparsed_chars = 0

    # -------------------------------------------------------------------------- loading
    @classmethod
    def load(cls, project_dir: Path) -> ProjectDocument:
        """Read ``PROJECT_DIR/project.yaml`` (or the file given).

        Raises:
            ProjectError: the file is missing or unreadable.
            ProjectValidationError: not YAML, not a mapping, or a format that cannot be upgraded.
        """
        path = project_file(Path(project_dir))
        remove_stale_temporaries(path.parent)  # debris of a save interrupted by a crash
        if not path.is_file():
            raise ProjectError(f"{path}: no project file (expected {PROJECT_FILE} in the folder)")
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as error:
            raise ProjectError(f"{path}: cannot read the project file: {error}") from error
        return cls(path, text)

    @classmethod
    def of_data(cls, path: Path, data: Mapping[str, Any]) -> ProjectDocument:
        """A document of plain ``data`` (a project sent as JSON) as if it were the file
        ``path``: its issues name the data paths (their lines are those of ``data``
        written as YAML).

        Raises:
            ProjectValidationError: not a mapping, or a format that cannot be upgraded.
        """
        return cls(path, dump_yaml(dict(data)))

    @property
    def project_dir(self) -> Path:
        """The folder of the project."""
        return self.path.parent

    @property
    def file(self) -> str:
        """The project file's name as printed in messages."""
        return str(self.path)

    # ----------------------------------------------------------------------- validation
    def plain(self) -> dict[str, Any]:
        """The data as plain Python."""
        plain: dict[str, Any] = to_plain(self.data)
        return plain

    @property
    def spec(self) -> ProjectSpec:
        """The validated :class:`~studio.project.schema.ProjectSpec` (schema checks only).

        Raises:
            ProjectValidationError: every schema error, at its position.
        """
        return spec_of_document(self)

    def position(self, path: Sequence[str | int], *, key: bool = False) -> tuple[int, int]:
        """Line and column of ``path`` (see :func:`position`)."""
        return position(self.data, path, key=key)

    def issue(self, path: Sequence[str | int], message: str, *, key: bool = False) -> ProjectIssue:
        """An issue at ``path`` of this file."""
        shown = resolved_path(self.data, path) if not key else tuple(path)
        line, column = self.position(path, key=key)
        return ProjectIssue(self.file, message, shown, line, column)

    # -------------------------------------------------------------------------- editing
    def _resolve(self, path: Sequence[str | int]) -> tuple[Any, str | int, DataPath]:
        """The container of the last element of ``path``, that element's key, and the
        path with list items given by index."""
        if not path:
            raise KeyError("empty path")
        node: Any = self.data
        resolved: list[str | int] = []
        for part in path[:-1]:
            node, key = self._step(node, part, resolved)
            node = node[key]
            resolved.append(key)
        container, key = self._step(node, path[-1], resolved, allow_new=True)
        return container, key, (*resolved, key)

    @staticmethod
    def _step(
        node: Any, part: str | int, resolved: Sequence[str | int], *, allow_new: bool = False
    ) -> tuple[Any, str | int]:
        where = ".".join(str(p) for p in resolved) or "the top level"
        if isinstance(node, list):
            if isinstance(part, int):
                if not -len(node) <= part < len(node):
                    raise KeyError(f"{where}: no item {part}")
                return node, part % len(node)
            for index, item in enumerate(node):
                if isinstance(item, Mapping) and item.get("name") == part:
                    return node, index
            raise KeyError(f"{where}: no item named {part!r}")
        if isinstance(node, Mapping):
            if not isinstance(part, str):
                raise KeyError(f"{where}: {part!r} is not a key")
            if part not in node and not allow_new:
                raise KeyError(f"{where}: no key {part!r}")
            return node, part
        raise KeyError(f"{where} is a value, not a mapping or list")

    def get(self, path: Sequence[str | int]) -> Any:
        """The (plain) value at ``path``; list items may be addressed by their ``name``."""
        container, key, _ = self._resolve(path)
        return to_plain(container[key])

    def replace_text(self, text: str) -> None:
        """Take ``text`` as the whole new content (parsed; written by the next :meth:`save`).

        Raises:
            ProjectValidationError: ``text`` is not YAML.
        """
        self._reload(text)

    def _reload(self, text: str) -> None:
        """Take ``text`` as the current content (after an edit made in the text)."""
        data, _ = load_yaml_text(text, self.file)
        self.data = data
        self._text = text

    def _text_edit(self) -> str | None:
        """The text to splice the next edit into, or None: edit the parsed data instead.

        An edit made in the text re-parses the whole file (the next edit needs the new
        positions), so a save of many edits to a large file would cost edits × size; past
        :data:`TEXT_EDIT_BUDGET_CHARS` re-parsed characters the remaining edits go to the
        round-trip data, whose dump keeps comments and key order (not every spacing).
        """
        if self._text is None or self._reparsed_chars >= TEXT_EDIT_BUDGET_CHARS:
            return None
        self._reparsed_chars += len(self._text)
        return self._text

    def set(self, path: Sequence[str | int], value: Any) -> None:
        """Set the value at ``path`` (e.g. ``("constraint_controllers", "CC_TraceLine", "kp")``).

        List items are addressed by index or by their ``name``; a missing last key of a
        mapping is added at its end. Scalars and flow collections are replaced in the text
        itself, so nothing else of the file changes, not even its spacing.
        """
        container, key, indexed = self._resolve(path)
        exists = (isinstance(container, Mapping) and key in container) or isinstance(
            container, list
        )
        if exists:
            old = to_plain(container[key])
            if old == value and type(old) is type(value):
                return
            text = self._text_edit()
            if text is not None:
                spliced = splice_value(text, indexed, value)
                if spliced is not None:
                    self._reload(spliced)
                    return
        container[key] = value
        self._text = None

    def append(self, path: Sequence[str | int], item: Any, *, after: str | None = None) -> None:
        """Append ``item`` to the list at ``path``; a missing top-level list is created (as
        text at the end of the file, or after the key ``after``)."""
        top_level = len(path) == 1 and isinstance(path[0], str)
        text = self._text_edit() if top_level and isinstance(item, dict) else None
        if text is not None:
            name = str(path[0])
            if name in self.data:
                appended = append_item(text, name, item)
            else:
                appended = append_block(text, name, [item])
            if appended is not None:
                self._reload(appended)
                return
        if len(path) == 1 and isinstance(path[0], str) and path[0] not in self.data:
            keys = list(self.data)
            index = keys.index(after) + 1 if after in keys else len(keys)
            self.data.insert(index, path[0], CommentedSeq())
        container, key, _ = self._resolve(path)
        target = container[key]
        if not isinstance(target, list):
            raise KeyError(f"{'.'.join(map(str, path))} is not a list")
        target.append(item)
        self._text = None

    def remove(self, path: Sequence[str | int]) -> None:
        """Remove the key or list item at ``path``."""
        container, key, _ = self._resolve(path)
        del container[key]
        self._text = None

    @property
    def changed(self) -> bool:
        """Whether the content differs from the file (edits or format upgrades)."""
        return self._text != self.text

    def dumps(self) -> str:
        """The text the file would get: exactly the text read when nothing changed."""
        if self._text is not None:
            return self._text
        return dump_yaml(self.data, self._indentation)

    def save(self, path: Path | None = None, *, backup: bool = True) -> Path:
        """Write the project atomically (temporary file + rename), the previous version
        kept as ``project.yaml.bak``; returns the path written."""
        target = path or self.path
        text = self.dumps()
        atomic_write_text(target, text, backup=backup)
        if target == self.path:
            self.text = text
            self._reload(text)
            self._reparsed_chars = 0
        return target
