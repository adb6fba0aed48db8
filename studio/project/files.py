"""Atomic file writes that keep the previous version as a backup, and no debris.

A write goes to a temporary file ``.NAME.PID.RANDOM.tmp`` in the same folder, synced, then
renamed over the target. A crash (kill -9) between the two leaves that temporary file;
:func:`remove_stale_temporaries`, called when a project is opened, removes those whose
writing process (the PID in the name) no longer runs.
"""

from __future__ import annotations

import contextlib
import os
import re
import tempfile
import time
from pathlib import Path

BACKUP_SUFFIX = ".bak"
#: ``.project.yaml.1234.abcd_x.tmp`` (and ``.project.yaml.bak.…``): a temporary file of a
#: write by process 1234. Older names without the PID are recognised too.
_TEMPORARY = re.compile(r"^\.(?P<name>.+?)\.(?:(?P<pid>\d+)\.)?[A-Za-z0-9_]{6,}\.tmp$")
#: Age after which a temporary file without a PID in its name is debris [s].
STALE_AFTER_S = 60.0


def _running(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale_temporaries(directory: Path) -> list[Path]:
    """Remove the temporary files that interrupted writes left in ``directory``; returns
    them. A file whose process still runs (a write in progress) is kept."""
    removed: list[Path] = []
    try:
        entries = list(directory.iterdir())
    except OSError:
        return removed
    now = time.time()
    for entry in entries:
        match = _TEMPORARY.match(entry.name)
        if match is None or not entry.is_file() or entry.is_symlink():
            continue
        pid = match.group("pid")
        try:
            stale = (not _running(int(pid))) if pid else now - entry.stat().st_mtime > STALE_AFTER_S
            if stale:
                entry.unlink()
                removed.append(entry)
        except OSError:
            continue
    return removed


def backup_path(path: Path) -> Path:
    """Where the previous version of ``path`` is kept (``project.yaml.bak``)."""
    return path.with_name(path.name + BACKUP_SUFFIX)


def _write_temporary(directory: Path, name: str, data: bytes, mode: int | None) -> Path:
    """Write ``data`` to a new temporary file in ``directory`` and sync it to disk."""
    handle, temporary = tempfile.mkstemp(
        dir=directory, prefix=f".{name}.{os.getpid()}.", suffix=".tmp"
    )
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
