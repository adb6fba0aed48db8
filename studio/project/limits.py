"""Budgets for reading outside data: YAML and JSON that cannot exhaust or crash a reader.

Every file or body that comes from outside (``project.yaml``, skill files, a task
package's ``task.yaml`` and parameter files, JSON bodies) is read through this module:

* **YAML**, with PyYAML (:func:`load_yaml_data`) or ruamel.yaml (:func:`guard_ruamel`),
  through a composer that counts, while the document is being composed (before any Python
  object is built):

  - aliases (``*name``): at most :data:`MAX_ALIASES`; an alias to a node that is still
    open (a recursive structure) is refused;
  - the *expanded* size: each node counts 1 plus the expanded sizes of its children, an
    alias counting the whole node it points to, so a "billion laughs" document (anchors
    nested 9 deep, 2 KB of text, 10⁹ nodes expanded) is refused at
    :data:`MAX_NODES` nodes after composing a few hundred, and a list of a million
    numbers once it reaches that many;
  - the nesting depth: at most :data:`MAX_DEPTH` (composing is recursive; 5,000 levels
    would overflow Python's stack);
  - number scalars of more than :data:`MAX_NUMBER_CHARS` characters (a 5,000-digit
    integer costs quadratic time to convert, and Python refuses it);
  - merge keys (``<<:``), which the project formats do not use;

  and a text of more than :data:`MAX_TEXT_BYTES` is refused before parsing.
* **JSON** (:func:`load_json_data`, :func:`json_depth`): the same depth limit; Python's
  parser would raise ``RecursionError`` at about 1,000 levels; numbers are finite (no
  ``NaN`` or ``Infinity``, which JSON does not have, and no ``1e400``, which overflows) and
  of at most :data:`MAX_NUMBER_CHARS` characters;
* **gzip** (:func:`gunzip_limited`): unpacked while counting, refused past a size (a
  gzip bomb of 100 KB unpacks to 100 MB).

Every refusal is a :class:`DataLimitError` (a :class:`~studio.project.errors.ProjectError`,
one line, ``file:line:column: message``); for ruamel it is a ``MarkedYAMLError``, which the
round-trip reader reports at its position like a syntax error.
"""

from __future__ import annotations

import json
import math
import re
import zlib
from typing import Any

import numpy as np
import yaml
from ruamel.yaml import YAML
from ruamel.yaml.composer import Composer as RuamelComposer
from ruamel.yaml.error import MarkedYAMLError as RuamelMarkedError
from ruamel.yaml.error import YAMLError as RuamelYAMLError
from ruamel.yaml.events import AliasEvent as RuamelAliasEvent

from studio.project.errors import ProjectError

#: Aliases (``*name``) one document may use.
MAX_ALIASES = 64
#: Nodes of one document, aliases expanded (the largest example project has about 400; a
#: 5,000-point path about 20,000).
MAX_NODES = 50_000
#: Nesting depth of mappings and lists (project files nest about 8 deep).
MAX_DEPTH = 64
#: Characters of a number scalar (a float64 needs 25).
MAX_NUMBER_CHARS = 64
#: Size of a YAML or JSON text [bytes] (the largest example project is 10 KB).
MAX_TEXT_BYTES = 4 << 20

_NUMBER_TAGS = frozenset({"tag:yaml.org,2002:int", "tag:yaml.org,2002:float"})
_MERGE_TAG = "tag:yaml.org,2002:merge"


class DataLimitError(ProjectError):
    """Outside data that is unreadable or beyond a budget (one line: where and why)."""


class _Budget:
    """The counters of one document being composed."""

    def __init__(self) -> None:
        self.aliases = 0
        self.depth = 0
        #: per open node, the expanded size of its finished children
        self.open: list[int] = []
        #: expanded size of every finished node, by ``id``
        self.sizes: dict[int, int] = {}
        self.nodes: list[Any] = []  # keeps the ids above valid while composing

    def problem_before(self, is_alias: bool) -> str | None:
        """Why composing the next node is refused (None: go on)."""
        if is_alias:
            self.aliases += 1
            if self.aliases > MAX_ALIASES:
                return f"more than {MAX_ALIASES} aliases (*name) in one document"
            return None
        if self.depth >= MAX_DEPTH:
            return f"nested deeper than {MAX_DEPTH} levels"
        return None

    def finished(self, node: Any, is_alias: bool) -> str | None:
        """Account for a composed node; why the document is refused (None: within budget)."""
        if is_alias:
            size = self.sizes.get(id(node))
            if size is None:
                return "an alias refers to a node that contains it (a recursive structure)"
        else:
            size = 1 + self.open.pop()
            self.sizes[id(node)] = size
            self.nodes.append(node)
            problem = _scalar_problem(node)
            if problem is not None:
                return problem
        if self.open:
            self.open[-1] += size  # refused while the parent is still open: a list of a
            size = max(size, self.open[-1])  # million numbers stops at the budget
        if size > MAX_NODES:
            return f"more than {MAX_NODES} values once aliases are expanded"
        return None


def _scalar_problem(node: Any) -> str | None:
    tag = getattr(node, "tag", None)
    value = getattr(node, "value", None)
    if isinstance(value, str) and tag in _NUMBER_TAGS and len(value) > MAX_NUMBER_CHARS:
        return f"a number of {len(value)} characters (at most {MAX_NUMBER_CHARS})"
    if isinstance(value, list):
        for item in value:
            key = item[0] if isinstance(item, tuple) else None
            if key is not None and getattr(key, "tag", None) == _MERGE_TAG:
                return "merge keys (<<) are not supported"
    return None


# ---------------------------------------------------------------------------- PyYAML
class BudgetLoader(yaml.SafeLoader):
    """PyYAML's safe loader with the budgets of this module (see the module's docstring)."""

    def __init__(self, stream: Any) -> None:
        super().__init__(stream)
        self.budget = _Budget()

    def compose_node(self, parent: Any, index: Any) -> Any:
        is_alias = self.check_event(yaml.AliasEvent)
        mark = self.peek_event().start_mark  # type: ignore[no-untyped-call]
        problem = self.budget.problem_before(is_alias)
        if problem is not None:
            raise yaml.composer.ComposerError(None, None, problem, mark)
        if not is_alias:
            self.budget.depth += 1
            self.budget.open.append(0)
        node = super().compose_node(parent, index)
        if not is_alias:
            self.budget.depth -= 1
        problem = self.budget.finished(node, is_alias)
        if problem is not None:
            raise yaml.composer.ComposerError(None, None, problem, mark)
        return node


def _yaml_where(where: str, error: yaml.YAMLError, text: str) -> str:
    if isinstance(error, yaml.reader.ReaderError):
        line, column, message = reader_problem(text, error)
        return f"{where}:{line}:{column}: not valid YAML: {message}"
    mark = getattr(error, "problem_mark", None) or getattr(error, "context_mark", None)
    problem = getattr(error, "problem", None) or str(error)
    position = f":{mark.line + 1}:{mark.column + 1}" if mark is not None else ""
    return f"{where}{position}: not valid YAML: {problem}".replace("\n", " ")


def reader_problem(text: str, error: BaseException) -> tuple[int, int, str]:
    """Line, column (from 1) and one-line reason of an error outside YAML's grammar (a
    character the reader refuses, such as NUL, or a number Python cannot convert)."""
    position = getattr(error, "position", None)
    line, column = 1, 1
    if isinstance(position, int) and 0 <= position <= len(text):
        line = text.count("\n", 0, position) + 1
        column = position - (text.rfind("\n", 0, position) + 1) + 1
    reason = getattr(error, "reason", None)
    character = getattr(error, "character", None)
    if isinstance(reason, str) and character is not None:
        code = ord(character) if isinstance(character, str) else int(character)
        message = f"character #x{code:04x} is not allowed ({reason})"
    else:
        message = " ".join(str(error).split())[:200]
    return line, column, message


def _size(count: int) -> str:
    return f"{count >> 20} MB" if count >= 1 << 20 else f"{count} bytes"


def check_text_size(text: str | bytes, where: str, max_bytes: int = MAX_TEXT_BYTES) -> None:
    """Refuse a text above ``max_bytes`` (:data:`MAX_TEXT_BYTES`)."""
    if len(text) > max_bytes:
        raise DataLimitError(f"{where}: more than {_size(max_bytes)} of text")


def gunzip_limited(data: bytes, where: str, max_bytes: int) -> bytes:
    """The unpacked bytes of a gzip file, refused as soon as they pass ``max_bytes``.

    Raises:
        DataLimitError: not gzip data, damaged, or more than ``max_bytes`` unpacked.
    """
    unpacker = zlib.decompressobj(wbits=31)  # 31: a gzip header and trailer
    try:
        out = unpacker.decompress(data, max_bytes + 1)
        if len(out) > max_bytes or unpacker.unconsumed_tail:
            raise DataLimitError(f"{where}: more than {_size(max_bytes)} unpacked")
        out += unpacker.flush()
    except zlib.error as error:
        raise DataLimitError(f"{where}: not readable gzip data: {error}") from None
    if not unpacker.eof:
        raise DataLimitError(f"{where}: not readable gzip data: the file is cut short")
    return out


def check_yaml_text(text: str | bytes, where: str) -> None:
    """Refuse a YAML text above :data:`MAX_TEXT_BYTES`, or one whose flow brackets nest
    deeper than :data:`MAX_DEPTH` (PyYAML's and ruamel's scanners take time quadratic in
    the nesting of flow collections, 1.5 s for 5,000 levels, before the composer could
    refuse it; brackets in quoted strings and comments are not counted)."""
    check_text_size(text, where)
    raw = text.encode("utf-8", "replace") if isinstance(text, str) else text
    # every value costs a separator: a comma, a line or a key; ruamel composes about 10,000
    # values a second, so a list of a million numbers is refused before it is parsed
    separators = raw.count(b",") + raw.count(b"\n") + raw.count(b": ")
    if separators > 2 * MAX_NODES:
        raise DataLimitError(f"{where}: not valid YAML: more than {MAX_NODES} values "
                             f"(about {separators // 2} values in the text)")
    if raw.count(b"[") + raw.count(b"{") > MAX_DEPTH:
        depth = json_depth(_YAML_COMMENT.sub(b"", _YAML_QUOTED.sub(b'""', raw)), strings=False)
        if depth > MAX_DEPTH:
            raise DataLimitError(f"{where}: not valid YAML: nested deeper than {MAX_DEPTH} "
                                 f"levels ({depth} brackets deep)")


def load_yaml_data(text: str | bytes, where: str) -> Any:
    """Plain data of a YAML text (safe tags only), within the budgets.

    Raises:
        DataLimitError: not UTF-8, not YAML, or beyond a budget (``where:line:col: …``).
    """
    check_yaml_text(text, where)
    if isinstance(text, bytes):
        try:
            text = text.decode("utf-8")
        except UnicodeDecodeError as error:
            raise DataLimitError(f"{where}: not UTF-8 text: {error}") from None
    try:
        return yaml.load(text, Loader=BudgetLoader)
    except yaml.YAMLError as error:
        raise DataLimitError(_yaml_where(where, error, text)) from None
    except (ValueError, RecursionError, MemoryError) as error:
        line, column, message = reader_problem(text, error)
        raise DataLimitError(f"{where}:{line}:{column}: not valid YAML: {message}") from None


# ---------------------------------------------------------------------------- ruamel
class _RuamelLimitError(RuamelMarkedError):
    """A budget refusal in ruamel's terms (reported like a syntax error, at its mark)."""


class BudgetComposer(RuamelComposer):
    """ruamel.yaml's composer with the budgets of this module."""

    def __init__(self, loader: Any = None) -> None:
        super().__init__(loader)
        self.budget = _Budget()

    def compose_node(self, parent: Any, index: Any) -> Any:
        is_alias = self.parser.check_event(RuamelAliasEvent)
        mark = self.parser.peek_event().start_mark
        problem = self.budget.problem_before(is_alias)
        if problem is not None:
            raise _RuamelLimitError(None, None, problem, mark)
        if not is_alias:
            self.budget.depth += 1
            self.budget.open.append(0)
        node = super().compose_node(parent, index)
        if not is_alias:
            self.budget.depth -= 1
        problem = self.budget.finished(node, is_alias)
        if problem is not None:
            raise _RuamelLimitError(None, None, problem, mark)
        return node


def guard_ruamel(instance: YAML) -> YAML:
    """Make a ruamel ``YAML`` instance compose with the budgets (returns it)."""
    instance.Composer = BudgetComposer
    return instance


#: What a ruamel load may raise on bad text besides ``MarkedYAMLError`` (the reader's
#: errors for a NUL byte or bad UTF-8, Python's limits on huge numbers).
RUAMEL_LOAD_ERRORS = (RuamelYAMLError, ValueError, RecursionError, MemoryError)


# ------------------------------------------------------------------------------ JSON
_JSON_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"', re.DOTALL)
_YAML_QUOTED = re.compile(rb'"(?:[^"\\\n]|\\.)*"|\'(?:[^\'\n]|\'\')*\'')
_YAML_COMMENT = re.compile(rb"(?m)(?:^|(?<=\s))#.*$")
_OPEN = np.frombuffer(b"[{", dtype=np.uint8)
_CLOSE = np.frombuffer(b"]}", dtype=np.uint8)


def json_depth(body: bytes, *, strings: bool = True) -> int:
    """The deepest nesting of ``[`` and ``{`` in a JSON text (strings skipped).

    Vectorised (a regular expression removes the strings, numpy sums the brackets), so a
    1 MB body costs about a millisecond; for text that is not JSON the figure is only an
    upper bound of what a parser would reach.
    """
    bare = _JSON_STRING.sub(b'""', body) if strings else body
    codes = np.frombuffer(bare, dtype=np.uint8)
    if codes.size == 0:
        return 0
    steps = np.isin(codes, _OPEN).astype(np.int32) - np.isin(codes, _CLOSE).astype(np.int32)
    return int(np.cumsum(steps).max(initial=0))


def _no_constant(name: str) -> float:
    raise ValueError(f"{name} is not a JSON number")


def _short_int(text: str) -> int:
    if len(text) > MAX_NUMBER_CHARS:
        raise ValueError(f"a number of {len(text)} characters (at most {MAX_NUMBER_CHARS})")
    return int(text)


def _finite_float(text: str) -> float:
    if len(text) > MAX_NUMBER_CHARS:
        raise ValueError(f"a number of {len(text)} characters (at most {MAX_NUMBER_CHARS})")
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"the number {text} is beyond the range of a float")
    return value


def load_json_data(text: str | bytes, where: str, max_bytes: int = MAX_TEXT_BYTES) -> Any:
    """Plain data of a JSON text, within :data:`MAX_DEPTH` and ``max_bytes``
    (:data:`MAX_TEXT_BYTES`).

    Raises:
        DataLimitError: not UTF-8, not JSON, too large or too deep.
    """
    check_text_size(text, where, max_bytes)
    raw = text.encode("utf-8") if isinstance(text, str) else text
    depth = json_depth(raw)
    if depth > MAX_DEPTH:
        raise DataLimitError(f"{where}: JSON nested deeper than {MAX_DEPTH} levels ({depth})")
    try:
        return json.loads(raw.decode("utf-8"), parse_constant=_no_constant,
                          parse_float=_finite_float, parse_int=_short_int)
    except UnicodeDecodeError as error:
        raise DataLimitError(f"{where}: not UTF-8 text: {error}") from None
    except (ValueError, RecursionError) as error:
        raise DataLimitError(f"{where}: not valid JSON: {error}") from None


__all__ = [
    "MAX_ALIASES",
    "MAX_DEPTH",
    "MAX_NODES",
    "MAX_NUMBER_CHARS",
    "MAX_TEXT_BYTES",
    "RUAMEL_LOAD_ERRORS",
    "BudgetComposer",
    "BudgetLoader",
    "DataLimitError",
    "check_text_size",
    "check_yaml_text",
    "guard_ruamel",
    "gunzip_limited",
    "json_depth",
    "load_json_data",
    "load_yaml_data",
    "reader_problem",
]
