"""Upgrading project files of an older ``format`` to the current one.

:data:`MIGRATIONS` maps a format version ``n`` to the function that upgrades a project of
format ``n`` to ``n + 1``. A migration edits the round-trip YAML mapping in place (so the
user's comments and layout survive) and returns what it changed, in words. Loading a
project applies the chain of migrations in memory and reports every message; the file
itself changes only when the project is saved.
"""

from __future__ import annotations

from collections.abc import Callable, MutableMapping
from typing import Any

from studio.project.schema import FORMAT_VERSION

#: A migration: edits the data in place and describes what it did.
Migration = Callable[[MutableMapping[str, Any]], str]


def _rename_key(mapping: MutableMapping[str, Any], old: str, new: str) -> bool:
    """Rename ``old`` to ``new`` keeping its place (round-trip maps support ``insert``)."""
    if old not in mapping or new in mapping:
        return False
    keys = list(mapping)
    position = keys.index(old)
    comments = getattr(getattr(mapping, "ca", None), "items", {})
    comment = comments.pop(old, None)
    value = mapping.pop(old)
    insert = getattr(mapping, "insert", None)
    if insert is not None:
        insert(position, new, value)
    else:
        mapping[new] = value
    if comment is not None:
        comments[new] = comment
    return True


def migrate_0_to_1(data: MutableMapping[str, Any]) -> str:
    """Format 0, the drafts before versioning: no ``format:`` key, ``rate:`` for the
    control rate and ``robot:`` for the body of an object frame."""
    changes = ["added 'format: 1'"]
    if _rename_key(data, "rate", "rate_hz"):
        changes.append("renamed 'rate' to 'rate_hz'")
    frames = data.get("object_frames")
    renamed = 0
    if isinstance(frames, list):
        for frame in frames:
            if isinstance(frame, MutableMapping) and _rename_key(frame, "robot", "body"):
                renamed += 1
    if renamed:
        changes.append(f"renamed 'robot' to 'body' in {renamed} object frame(s)")
    insert = getattr(data, "insert", None)
    if insert is not None:
        insert(0, "format", 1)
    else:
        data["format"] = 1
    return ", ".join(changes)


MIGRATIONS: dict[int, Migration] = {0: migrate_0_to_1}


class MigrationError(ValueError):
    """The project's format cannot be upgraded (newer than this studio, or unknown)."""


def file_format(data: MutableMapping[str, Any]) -> int:
    """The ``format`` of a project's data (0 when the key is absent)."""
    version = data.get("format", 0)
    if isinstance(version, bool) or not isinstance(version, int):
        raise MigrationError(f"format must be an integer, got {version!r}")
    return version


def migrate(data: MutableMapping[str, Any]) -> list[str]:
    """Upgrade ``data`` in place to :data:`FORMAT_VERSION`; returns one message per step.

    Raises:
        MigrationError: the format is newer than this studio's, or no migration exists.
    """
    version = file_format(data)
    if version > FORMAT_VERSION:
        raise MigrationError(
            f"format {version} is newer than this version of iTaSC Studio reads "
            f"(format {FORMAT_VERSION}); update iTaSC Studio"
        )
    messages: list[str] = []
    while version < FORMAT_VERSION:
        step = MIGRATIONS.get(version)
        if step is None:
            raise MigrationError(
                f"format {version} is not supported (no migration to {version + 1})"
            )
        messages.append(f"upgraded from format {version} to {version + 1}: {step(data)}")
        version += 1
        if "format" in data:
            data["format"] = version
    return messages
