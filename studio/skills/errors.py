"""Errors of the skills layer and source positions (file:line:column) for them."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class SourcePos:
    """A position in a skill file; ``line`` and ``column`` count from 1."""

    file: str
    line: int
    column: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}"

    def shifted(self, columns: int) -> SourcePos:
        """The position ``columns`` characters further on the same line."""
        return SourcePos(self.file, self.line, self.column + columns)


@dataclass(frozen=True, slots=True)
class Issue:
    """One problem found while validating skills (``pos`` is None for code-built FSMs)."""

    message: str
    pos: SourcePos | None = None

    def __str__(self) -> str:
        return f"{self.pos}: {self.message}" if self.pos is not None else self.message


class SkillError(ValueError):
    """A skill (FSM, action, monitor) is invalid or failed while running."""


class SkillFileError(SkillError):
    """Skill files are invalid; ``issues`` lists every problem found (all at once)."""

    def __init__(self, issues: Sequence[Issue]) -> None:
        self.issues = list(issues)
        count = len(self.issues)
        lines = "\n".join(f"  {issue}" for issue in self.issues)
        super().__init__(f"{count} problem{'s' if count != 1 else ''} in skill files:\n{lines}")
