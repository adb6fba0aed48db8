"""Renaming the references of skill files to a constraint-controller or a VKC.

A skill names a CC as a value (``task: CC_Laser``, an action's ``task:``) or inside a
condition (``error(CC_Laser) < 0.001``, ``y(CC_Laser.x)``), and a VKC inside a condition
(``feature(VKC_Laser.d)``): a YAML *scalar value* (comments and keys do not count) that
holds the name as a whole word, not preceded by ``.`` or a word character and not followed
by a word character.

:func:`rename_in_text` renames such words in a file's text, touching only the source span
of each matching scalar value (comments, quoting and layout stay byte for byte), and
:func:`renamed_texts` gives the new texts of the files of a folder that change. The session
(``backend.session``) runs its skills from these texts after a rename and writes them when
the project is saved.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path

import yaml

__all__ = ["rename_in_text", "renamed_texts"]


def _pattern(names: Mapping[str, str]) -> re.Pattern[str]:
    """Any of ``names`` as a whole word (longest first, so that ``CC_a`` loses to ``CC_ab``)."""
    words = "|".join(re.escape(n) for n in sorted(names, key=len, reverse=True))
    return re.compile(rf"(?<![\w.])({words})(?!\w)")


def _value_scalars(node: yaml.Node) -> list[yaml.ScalarNode]:
    """The scalars under ``node`` that are values or list items (not mapping keys)."""
    if isinstance(node, yaml.ScalarNode):
        return [node]
    found: list[yaml.ScalarNode] = []
    if isinstance(node, yaml.SequenceNode):
        for item in node.value:
            found.extend(_value_scalars(item))
    elif isinstance(node, yaml.MappingNode):
        for _, value in node.value:
            found.extend(_value_scalars(value))
    return found


def rename_in_text(text: str, renames: Mapping[str, str]) -> str:
    """``text`` (a skill file) with the names of ``renames`` (old → new, all at once)
    renamed inside its scalar values only: the source span of each scalar is rewritten, so
    comments, quoting, line breaks and every other byte stay as they are. A text that does
    not parse is returned unchanged."""
    if not renames or not any(name in text for name in renames):
        return text
    try:
        root = yaml.compose(text, Loader=yaml.CSafeLoader if hasattr(yaml, "CSafeLoader")
                            else yaml.SafeLoader)
    except yaml.YAMLError:
        return text
    if root is None:
        return text
    pattern = _pattern(renames)
    spans = sorted(
        {(n.start_mark.index, n.end_mark.index) for n in _value_scalars(root)
         if isinstance(n.value, str) and pattern.search(n.value)},
        reverse=True,
    )
    for begin, end in spans:
        source = text[begin:end]
        text = text[:begin] + pattern.sub(lambda m: renames[m.group(1)], source) + text[end:]
    return text


def renamed_texts(folder: Path, renames: Mapping[str, str]) -> dict[str, str]:
    """The texts of the ``*.yaml`` skill files under ``folder`` that ``renames`` changes
    (:func:`rename_in_text`), by path relative to ``folder``; nothing is written."""
    if not renames or not folder.is_dir():
        return {}
    changed: dict[str, str] = {}
    for path in sorted(folder.rglob("*.yaml")):
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError):
            continue
        new = rename_in_text(text, renames)
        if new != text:
            changed[path.relative_to(folder).as_posix()] = new
    return changed
