"""Fixtures of the project-format tests."""

from __future__ import annotations

from pathlib import Path

import pytest
from project_helpers import TRACE_LINE, write_project


@pytest.fixture
def trace_line_copy(tmp_path: Path) -> Path:
    """A copy of projects/trace_line to edit."""
    return write_project(tmp_path / "trace_line", (TRACE_LINE / "project.yaml").read_text())
