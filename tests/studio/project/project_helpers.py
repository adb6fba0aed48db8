"""Shared paths and helpers of the project-format tests."""

from __future__ import annotations

import hashlib
from pathlib import Path

REPOSITORY = Path(__file__).resolve().parents[3]
PROJECTS = REPOSITORY / "projects"
TRACE_LINE = PROJECTS / "trace_line"
#: The iTaSC 2.0 manual's example configuration (a copy of the reference file).
MANUAL_LUA = Path(__file__).resolve().parent / "data" / "itasc_configuration.lua"


def write_project(folder: Path, text: str) -> Path:
    """Write ``text`` as ``folder/project.yaml``; returns the folder."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "project.yaml").write_text(text, encoding="utf-8")
    return folder


#: A project of other names than trace_line's (Arm, Desk, tool, desk_top) and no tasks: task
#: packages exported from trace_line are imported into it. ``{name}`` is the project's name.
PACKAGE_TARGET = """\
# A fresh project: other names everywhere; its task comes from a package.
format: 1
name: {name}
rate_hz: 500

robots:
  - name: Arm
    model: panda
    q: [-0.08197, -0.39602, -0.25369, -2.41234, -0.10797, 2.02545, 0.51619]

objects:
  - name: Desk
    model: table
    base: {{xyz: [0.4, 0.0, 0.0]}}
    parameters: {{size: [0.6, 0.8], height: 0.3}}

object_frames:
  - name: tool
    body: Arm
    segment: panda_hand_tcp
  - name: desk_top
    body: Desk
    segment: top

solver:
  name: Solver
  type: wdls
"""


def snapshot(folder: Path) -> dict[str, str]:
    """Every file and folder under ``folder``: files with a hash of their bytes, so two
    snapshots are equal only when nothing was added, removed or changed."""
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        if p.is_file()
        else "folder"
        for p in sorted(folder.rglob("*"))
    }
