"""The example projects as a newcomer opens them: each project has its own description."""

from __future__ import annotations

from pathlib import Path

from studio.project.yaml_io import ProjectDocument

PROJECTS = Path(__file__).resolve().parents[2] / "projects"


def test_every_example_has_its_own_description() -> None:
    descriptions = {
        p.name: str(ProjectDocument.load(p).plain().get("description", ""))
        for p in sorted(PROJECTS.iterdir()) if (p / "project.yaml").is_file()
    }
    assert all(descriptions.values()), descriptions
    assert len(set(descriptions.values())) == len(descriptions), descriptions
