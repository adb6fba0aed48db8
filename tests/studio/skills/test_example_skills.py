"""The example projects as a newcomer opens them: their skills check without a warning (an
intended end state such as HoldStill is marked ``final``), and each project has its own
description."""

from __future__ import annotations

from pathlib import Path

import pytest

from studio.project.yaml_io import ProjectDocument
from studio.skills.skill_checks import check_model
from studio.skills.skill_document import SkillDocument

PROJECTS = Path(__file__).resolve().parents[3] / "projects"
WITH_SKILLS = sorted(p.name for p in PROJECTS.iterdir() if (p / "skills").is_dir())


@pytest.mark.parametrize("name", WITH_SKILLS)
def test_example_skills_check_without_warnings(name: str) -> None:
    folder = PROJECTS / name / "skills"
    model = SkillDocument.load(folder).model()
    issues = check_model(model, folder)
    assert [(i.severity, i.message) for i in issues] == []
    if name.startswith("laser_tracing"):  # its intended end, marked final
        finals = [s.name for m in model.machines for s in m.states if s.final]
        assert "HoldStill" in finals


def test_every_example_has_its_own_description() -> None:
    descriptions = {
        p.name: str(ProjectDocument.load(p).plain().get("description", ""))
        for p in sorted(PROJECTS.iterdir()) if (p / "project.yaml").is_file()
    }
    assert all(descriptions.values()), descriptions
    assert len(set(descriptions.values())) == len(descriptions), descriptions
