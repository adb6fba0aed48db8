"""apply_spec: an edited ProjectSpec goes back into its file, changing only what differs."""

from __future__ import annotations

import difflib
import shutil
from pathlib import Path
from typing import Any

import pytest

from studio.project import yaml_io
from studio.project.schema import ObjectFrameSpec, Pose
from studio.project.sync import apply_spec
from studio.project.yaml_io import ProjectDocument

TRACE_LINE = Path(__file__).resolve().parents[3] / "projects" / "trace_line"


def _copy(tmp_path: Path) -> Path:
    target = tmp_path / "trace_line"
    shutil.copytree(TRACE_LINE, target)
    return target


def _changed_lines(before: str, after: str) -> list[str]:
    return [
        line
        for line in difflib.unified_diff(before.splitlines(), after.splitlines(), lineterm="")
        if line[:1] in "+-" and not line.startswith(("+++", "---"))
    ]


def test_unchanged_spec_changes_nothing(tmp_path: Path) -> None:
    document = ProjectDocument.load(_copy(tmp_path))
    before = document.dumps()
    assert apply_spec(document, document.spec) is False
    assert document.dumps() == before


def test_one_gain_changes_one_line_and_keeps_comments(tmp_path: Path) -> None:
    document = ProjectDocument.load(_copy(tmp_path))
    before = document.dumps()
    spec = document.spec
    cc = spec.constraint_controllers[0].model_copy(update={"kp": 25.0})
    edited = spec.model_copy(update={"constraint_controllers": [cc]})
    assert apply_spec(document, edited) is True
    after = document.dumps()
    changed = _changed_lines(before, after)
    assert len(changed) == 2, changed
    assert changed[0].startswith("-") and "kp: 10.0" in changed[0]
    assert changed[1].startswith("+") and "kp: 25.0" in changed[1]
    assert "# [1/s]" in changed[1]  # the trailing comment stays
    assert document.spec == edited


def test_added_and_removed_items(tmp_path: Path) -> None:
    project = _copy(tmp_path)
    document = ProjectDocument.load(project)
    spec = document.spec
    frame = ObjectFrameSpec(
        name="corner", body="Table", segment="top", offset=Pose(xyz=[0.3, 0.4, 0.0])
    )
    edited = spec.model_copy(
        update={"object_frames": [*spec.object_frames, frame], "description": "edited"}
    )
    apply_spec(document, edited)
    document.save()
    reloaded = ProjectDocument.load(project)
    assert reloaded.spec == edited
    text = (project / "project.yaml").read_text()
    assert "# trace_line: the example configuration" in text  # comments survive
    assert "name: corner" in text
    assert (project / "project.yaml.bak").is_file()
    # and back: removing the frame again restores the object frames as they were
    apply_spec(reloaded, spec.model_copy(update={"description": "edited"}))
    assert [f.name for f in reloaded.spec.object_frames] == ["endEffector_robot", "top_table"]


def test_default_valued_parts_are_written_compactly(tmp_path: Path) -> None:
    document = ProjectDocument.load(_copy(tmp_path))
    spec = document.spec
    solver = spec.solver.model_copy(update={"options": {"bound_max": 4.0}})
    edited = spec.model_copy(update={"solver": solver})
    before = document.dumps()
    apply_spec(document, edited)
    changed = _changed_lines(before, document.dumps())
    assert all("bound_max" in line or "options" in line for line in changed), changed
    assert document.spec == edited


def test_an_edit_ruamel_cannot_reemit_still_writes_a_valid_file(tmp_path: Path) -> None:
    """Found by schemathesis: emptying every list and the folded description used to give a
    file that did not parse; the result must always read back as the spec asked for."""
    project = _copy(tmp_path)
    document = ProjectDocument.load(project)
    edited = document.spec.model_copy(
        update={
            "name": "0",
            "description": "",
            "robots": [],
            "objects": [],
            "object_frames": [],
            "virtual_kinematic_chains": [],
            "constraint_controllers": [],
        }
    )
    apply_spec(document, edited)
    document.save()
    assert ProjectDocument.load(project).spec == edited


def test_an_edit_whose_text_splice_breaks_the_file_falls_back(tmp_path: Path) -> None:
    """Found by schemathesis: replacing every CC by a joint-only CC used to raise from inside
    the edit (a text splice that did not parse back)."""
    project = _copy(tmp_path)
    document = ProjectDocument.load(project)
    spec = document.spec
    cc = spec.constraint_controllers[0].model_copy(
        update={"name": "0", "vkc": None, "outputs": [""], "kp": 1.0, "active": False,
                "trajectory": None}
    )
    edited = spec.model_copy(
        update={"name": "0", "description": "", "robots": [], "objects": [],
                "object_frames": [], "virtual_kinematic_chains": [],
                "constraint_controllers": [cc]}
    )
    apply_spec(document, edited)
    document.save()
    assert ProjectDocument.load(project).spec == edited


def test_many_edits_of_a_large_project_re_parse_it_a_bounded_number_of_times(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Each edit made in the text re-parses the file; past TEXT_EDIT_BUDGET_CHARS the edits
    go to the parsed data, so 300 gains of a 300-CC project cost a few parses, not 300
    (the save took 77 s before), and the file still says exactly what was asked, its
    comments kept."""
    project = _copy(tmp_path)
    document = ProjectDocument.load(project)
    spec = document.spec
    template = spec.constraint_controllers[0]
    many = [template.model_copy(update={"name": f"CC_{i}"}) for i in range(300)]
    document.save()  # (the budget starts again at a save)
    assert apply_spec(document, spec.model_copy(update={"constraint_controllers": many}))
    document.save()
    parses: list[int] = []
    original = yaml_io.load_yaml_text

    def counted(text: str, file: str) -> Any:
        parses.append(len(text))
        return original(text, file)

    monkeypatch.setattr(yaml_io, "load_yaml_text", counted)
    edited = [cc.model_copy(update={"kp": 1.0 + i}) for i, cc in enumerate(many)]
    target = spec.model_copy(update={"constraint_controllers": edited})
    assert apply_spec(document, target)
    size = len(document.dumps())
    assert len(parses) <= yaml_io.TEXT_EDIT_BUDGET_CHARS // size + 3, (len(parses), size)
    assert document.spec == target
    # the comments survive the edits made in the data
    assert document.dumps().startswith("# trace_line: the example configuration")
