"""Helpers of the fuzz suite (a module of its own name: every test folder has a conftest)."""

from __future__ import annotations

import hashlib
from pathlib import Path

TRACE_LINE = Path(__file__).resolve().parents[2] / "projects" / "trace_line"
LOOPBACK = "http://127.0.0.1"


def digest(folder: Path) -> str:
    """A hash of every file under ``folder`` (names and bytes): "the project unchanged"."""
    hashed = hashlib.sha256()
    for path in sorted(folder.rglob("*")):
        if path.is_file():
            hashed.update(path.relative_to(folder).as_posix().encode() + b"\0")
            hashed.update(path.read_bytes())
    return hashed.hexdigest()
