"""Atomic file writes that keep the previous version as a backup."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

BACKUP_SUFFIX = ".bak"


def backup_path(path: Path) -> Path:
    """Where the previous version of ``path`` is kept (``project.yaml.bak``)."""
    return path.with_name(path.name + BACKUP_SUFFIX)


def _write_temporary(directory: Path, name: str, data: bytes, mode: int | None) -> Path:
    """Write ``data`` to a new temporary file in ``directory`` and sync it to disk."""
    handle, temporary = tempfile.mkstemp(dir=directory, prefix=f".{name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "wb") as stream:
            stream.write(data)
            stream.flush()
            os.fsync(stream.fileno())
        if mode is not None:
            os.chmod(temporary, mode)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(temporary)
        raise
    return Path(temporary)


def _sync_directory(directory: Path) -> None:
    with contextlib.suppress(OSError):
        descriptor = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(descriptor)
        finally:
            os.close(descriptor)


def atomic_write_bytes(path: Path, data: bytes, *, backup: bool = True) -> None:
    """Replace ``path`` by ``data`` atomically; keep the old content in ``path.bak``.

    The new content goes to a temporary file in the same folder, which is synced and then
    renamed over ``path`` (``os.replace``), so a reader or a crash sees either the old or
    the new file, never a half-written one. The backup is written the same way before the
    rename, so at every moment one complete copy of the previous version exists.
    """
    directory = path.parent
    mode: int | None = None
    if path.exists():
        mode = path.stat().st_mode & 0o7777
        if backup:
            previous = path.read_bytes()
            saved = _write_temporary(directory, backup_path(path).name, previous, mode)
            os.replace(saved, backup_path(path))
    temporary = _write_temporary(directory, path.name, data, mode)
    os.replace(temporary, path)
    _sync_directory(directory)


def atomic_write_text(path: Path, text: str, *, backup: bool = True) -> None:
    """:func:`atomic_write_bytes` for UTF-8 text."""
    atomic_write_bytes(path, text.encode("utf-8"), backup=backup)
