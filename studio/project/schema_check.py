"""The schema pass of a project's validation: pydantic's errors placed at their YAML
positions.

Each error's location is mapped back to the position of the value (or of the key, for
unknown keys) and the alternatives of a union are merged into one message. The document
is anything that can give its plain data and place an issue (:class:`LocatedDocument`,
which :class:`~studio.project.yaml_io.ProjectDocument` is), so this module depends on
neither the YAML reader nor the rest of the validation.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

from pydantic import ValidationError

from studio.project.errors import DataPath, ProjectIssue, ProjectValidationError
from studio.project.schema import ProjectSpec

__all__ = ["LocatedDocument", "schema_issues", "spec_of_document"]


class LocatedDocument(Protocol):
    """A project document that knows where its values are."""

    def plain(self) -> dict[str, Any]:
        """The data as plain Python."""
        ...

    def issue(self, path: Sequence[str | int], message: str, *, key: bool = False) -> ProjectIssue:
        """An issue at ``path`` of the document (at the key itself with ``key``)."""
        ...


def schema_issues(error: ValidationError, doc: LocatedDocument) -> list[ProjectIssue]:
    """pydantic's errors as issues at their YAML positions (union alternatives merged)."""
    grouped: dict[tuple[DataPath, bool], list[str]] = {}
    for entry in error.errors():
        loc = tuple(entry["loc"])
        key = entry["type"] == "extra_forbidden"
        path = loc if key else doc.issue(loc, "").path
        message = entry["msg"]
        if message.startswith("Value error, "):
            message = message[len("Value error, ") :]
        if key:
            message = "unknown key (not part of the format)"
        elif entry["type"] == "missing":
            message = f"missing key {loc[-1]!r}" if loc else "missing"
        messages = grouped.setdefault((path, key), [])
        if message not in messages:
            messages.append(message)
    return [doc.issue(path, " or ".join(messages), key=key)
            for (path, key), messages in grouped.items()]


def spec_of_document(doc: LocatedDocument) -> ProjectSpec:
    """The document's :class:`ProjectSpec` (schema checks only).

    Raises:
        ProjectValidationError: every schema error, at its position.
    """
    try:
        return ProjectSpec.model_validate(doc.plain())
    except ValidationError as error:
        raise ProjectValidationError(schema_issues(error, doc)) from None
