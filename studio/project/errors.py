"""Errors of project files, and one problem found in a project (``file:line:column``)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

#: A location in a project file's data: keys of mappings and indices of lists.
DataPath = tuple[str | int, ...]


class ProjectError(ValueError):
    """A project folder or file cannot be read, is invalid or cannot be built."""


@dataclass(frozen=True, slots=True)
class ProjectIssue:
    """One problem of a project, at ``file:line:column`` (line and column count from 1).

    ``path`` is where in the data it is (``("constraint_controllers", 0, "kp")``); it is
    also printed, dotted, before the message. ``line`` is 0 when no position is known.
    """

    file: str
    message: str
    path: DataPath = ()
    line: int = 0
    column: int = 0

    @property
    def where(self) -> str:
        """``file:line:column`` (or just the file when the position is unknown)."""
        if self.line <= 0:
            return self.file
        return f"{self.file}:{self.line}:{self.column}"

    def __str__(self) -> str:
        dotted = ".".join(str(part) for part in self.path)
        prefix = f"{dotted}: " if dotted else ""
        return f"{self.where}: {prefix}{self.message}"


class ProjectValidationError(ProjectError):
    """A project is invalid; ``issues`` holds every problem found (all at once, sorted)."""

    def __init__(self, issues: Sequence[ProjectIssue]) -> None:
        self.issues = sorted(issues, key=lambda i: (i.file, i.line, i.column, i.message))
        super().__init__("\n".join(str(issue) for issue in self.issues))

    @property
    def count(self) -> int:
        """How many problems there are."""
        return len(self.issues)
