"""Shared paths and helpers of the project-format tests."""

from __future__ import annotations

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
