"""Writing an edited :class:`ProjectSpec` back into its file without losing anything.

A session (the back end, a notebook) edits a project as a validated ``ProjectSpec``; the
file on disk holds comments, key order and formatting that the spec does not know about.
:func:`apply_spec` compares the spec the document holds now with the edited one and applies
only the differences to the :class:`~studio.project.yaml_io.ProjectDocument` (value edits,
list items added or removed by name), so everything the user wrote and nobody changed stays
byte for byte as it was.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from studio.project.schema import FORMAT_VERSION, ProjectSpec
from studio.project.yaml_io import ProjectDocument, dump_yaml

Path = tuple[str | int, ...]


def apply_spec(document: ProjectDocument, spec: ProjectSpec) -> bool:
    """Make ``document`` describe ``spec``, changing only what differs.

    Returns:
        Whether anything changed.
    """
    current = document.spec.model_dump(mode="json")
    target = spec.model_dump(mode="json")
    compact = spec.model_dump(mode="json", exclude_defaults=True)
    before = document.dumps()
    try:
        _sync(document, (), current, target, compact)
        faithful = _describes(document, spec)
    except (ValueError, KeyError):  # an edit of the text that does not parse back
        faithful = False
    if not faithful:
        # ruamel cannot re-emit every edited structure (e.g. a folded scalar emptied, a list
        # emptied under its comments): never write a file that does not say what was asked
        # for, write the project afresh instead (the previous file stays in the backup)
        fresh = {"format": FORMAT_VERSION, **compact}
        document.replace_text(FRESH_HEADER + dump_yaml(fresh))
    return document.dumps() != before


#: First line of a project file written afresh by :func:`apply_spec`.
FRESH_HEADER = "# written by iTaSC Studio (the previous version is kept as project.yaml.bak)\n"


def _describes(document: ProjectDocument, spec: ProjectSpec) -> bool:
    """Whether the document's text parses back into exactly ``spec``."""
    try:
        return ProjectDocument(document.path, document.dumps()).spec == spec
    except ValueError:  # ProjectError / ProjectValidationError: not YAML or not the schema
        return False


def _named(items: Sequence[Any]) -> bool:
    return all(isinstance(item, Mapping) and isinstance(item.get("name"), str) for item in items)


def _by_name(items: Sequence[Any] | None) -> dict[str, Any]:
    return {item["name"]: item for item in items or () if isinstance(item, Mapping)}


def _sync(document: ProjectDocument, path: Path, old: Any, new: Any, compact: Any) -> None:
    if old == new:
        return
    if isinstance(old, Mapping) and isinstance(new, Mapping) and set(old) == set(new):
        compact_map = compact if isinstance(compact, Mapping) else {}
        for key, value in new.items():
            _sync(document, (*path, key), old[key], value, compact_map.get(key, value))
        return
    if (
        isinstance(old, list)
        and isinstance(new, list)
        and path
        and _named(old)
        and _named(new)
        and _appends_only(old, new)
        and _exists(document, path)
    ):
        old_items, new_items = _by_name(old), _by_name(new)
        compact_items = _by_name(compact if isinstance(compact, list) else None)
        for name in old_items.keys() - new_items.keys():
            document.remove((*path, name))
        for name, item in new_items.items():
            if name in old_items:
                _sync(document, (*path, name), old_items[name], item, compact_items.get(name, item))
            else:
                document.append(path, compact_items.get(name, item))
        return
    _set(document, path, new, compact)


def _appends_only(old: Sequence[Any], new: Sequence[Any]) -> bool:
    """Whether ``new`` is ``old`` with items removed and new ones appended at the end (an
    edit by name keeps the order; otherwise the whole list is written, e.g. reordered
    joints of a custom chain)."""
    old_names = [item["name"] for item in old]
    new_names = [item["name"] for item in new]
    kept = [name for name in old_names if name in new_names]
    return new_names[: len(kept)] == kept and not set(new_names[len(kept) :]) & set(old_names)


def _exists(document: ProjectDocument, path: Path) -> bool:
    try:
        document.get(path)
    except KeyError:
        return False
    return True


def _set(document: ProjectDocument, path: Path, value: Any, compact: Any) -> None:
    """Set ``path``; where the file lacks a parent key, write the compact value there."""
    for depth in range(1, len(path)):
        if not _exists(document, path[:depth]):
            # the file leaves this part to its default: write only what differs from it
            document.set(path[:depth], _nest(path[depth:], compact))
            return
    document.set(path, value if _exists(document, path) else compact)


def _nest(rest: Path, value: Any) -> Any:
    for key in reversed(rest):
        value = {key: value}
    return value
