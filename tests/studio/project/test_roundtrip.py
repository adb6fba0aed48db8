"""Lossless round trip, atomic saves with a backup, and format migrations."""

from __future__ import annotations

import difflib
import os
from pathlib import Path

import pytest
from project_helpers import PROJECTS, write_project

from studio.cli import main
from studio.project.io import load_project
from studio.project.migrations import MIGRATIONS
from studio.project.yaml_io import ProjectDocument

#: A hand-written project full of comments and odd but valid formatting.
COMMENTED = """\
# A hand-written project.   Comments everywhere, odd spacing, both styles.
format: 1        # the format version
name: "commented"   # quoted on purpose
description: |
  A literal block:
    indented line kept as it is.
rate_hz: 250     # slower than usual

robots:
  # the arm
  - name: Robot
    model: panda
    base: {xyz: [0, 0, 0.0], rpy: [0, 0, 0]}   # flow style, ints and floats mixed
    q: [-0.08197, -0.39602, -0.25369, -2.41234, -0.10797, 2.02545, 0.51619]

objects:
  - name: Table      # the manual's table
    model: table
    base:
      xyz: [0.4, 0.0, 0.0]
      rpy: [0.0, 0.0, 0.0]
    parameters: {size: [0.6, 0.8], height: 0.3}

object_frames:
  - {name: endEffector_robot, body: Robot, segment: panda_hand_tcp}   # a flow item
  - name: top_table
    body: Table
    segment: 'top'


virtual_kinematic_chains:
  - name: VKC_TraceLine
    o1: endEffector_robot
    o2: top_table
    chain: cartesian    # x y z rx ry rz

constraint_controllers:
  - name: CC_TraceLine
    vkc: VKC_TraceLine
    priority: 1
    outputs: [x, y, z, rx, ry, rz]
    kp: 10.0                       # [1/s]
    weights: 1.0
    active: true
    trajectory:
      type: line
      start: [0.0, -0.15, 0.05, 3.141592653589793, 0.0, 0.0]
      end: [0.0, 0.15, 0.05, 3.141592653589793, 0.0, 0.0]
      speed: 0.1                   # [m/s]
      repeat: back_and_forth

solver:
  name: Solver
  type: wdls   # the manual's solver
# a trailing comment
"""


def diff(before: str, after: str) -> list[str]:
    """Changed lines (``-old``/``+new``) of a unified diff."""
    return [
        line
        for line in difflib.unified_diff(before.splitlines(), after.splitlines(), lineterm="")
        if line[:1] in "+-" and not line.startswith(("+++", "---"))
    ]


@pytest.fixture
def commented(tmp_path: Path) -> Path:
    return write_project(tmp_path / "commented", COMMENTED)


def test_the_commented_project_is_valid(commented: Path) -> None:
    assert load_project(commented).name == "commented"


def test_saving_unchanged_is_byte_identical(commented: Path) -> None:
    doc = ProjectDocument.load(commented)
    assert doc.spec.rate_hz == 250
    assert not doc.changed
    assert doc.dumps() == COMMENTED
    doc.save()
    assert (commented / "project.yaml").read_text() == COMMENTED


@pytest.mark.parametrize(
    "project", sorted(PROJECTS.glob("*/project.yaml")), ids=lambda p: p.parent.name
)
def test_examples_dump_byte_identical_after_a_no_op_edit(project: Path) -> None:
    doc = ProjectDocument.load(project)
    text = project.read_text()
    name = doc.get(("name",))
    doc.set(("name",), name + "_x")
    doc.set(("name",), name)
    assert doc.dumps() == text


def test_editing_one_gain_changes_only_that_value(commented: Path) -> None:
    doc = ProjectDocument.load(commented)
    doc.set(("constraint_controllers", "CC_TraceLine", "kp"), 5.0)
    assert doc.spec.constraint_controllers[0].kp == 5.0
    doc.save()
    after = (commented / "project.yaml").read_text()
    assert diff(COMMENTED, after) == [
        "-    kp: 10.0                       # [1/s]",
        "+    kp: 5.0                        # [1/s]",
    ]
    assert load_project(commented).constraint_controllers[0].kp == 5.0


def test_edits_by_index_and_new_keys(commented: Path) -> None:
    doc = ProjectDocument.load(commented)
    doc.set(("objects", 0, "base", "xyz"), [0.5, 0.0, 0.0])
    doc.set(("constraint_controllers", "CC_TraceLine", "max_error"), 0.1)
    changed = diff(COMMENTED, doc.dumps())
    assert "-      xyz: [0.4, 0.0, 0.0]" in changed
    assert any(line.startswith("+    max_error: 0.1") for line in changed)
    assert len(changed) == 3  # one replaced line (2) and one added line
    assert "+      xyz: [0.5, 0.0, 0.0]" in changed
    with pytest.raises(KeyError, match="no item named 'CC_Nope'"):
        doc.set(("constraint_controllers", "CC_Nope", "kp"), 1.0)


def test_save_is_atomic_and_keeps_a_backup(commented: Path) -> None:
    path = commented / "project.yaml"
    doc = ProjectDocument.load(commented)
    doc.set(("rate_hz",), 500)
    doc.save()
    assert (commented / "project.yaml.bak").read_text() == COMMENTED
    assert "rate_hz: 500     # slower than usual" in path.read_text()
    assert not [p for p in commented.iterdir() if p.name.endswith(".tmp")]


def test_a_crash_while_saving_loses_nothing(
    commented: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = commented / "project.yaml"
    doc = ProjectDocument.load(commented)
    doc.set(("rate_hz",), 100)
    real_replace = os.replace

    def crash(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> None:
        if Path(dst) == path:
            raise OSError("disk gone")
        real_replace(src, dst)

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(OSError, match="disk gone"):
        doc.save()
    assert path.read_text() == COMMENTED  # the old version is intact
    assert (commented / "project.yaml.bak").read_text() == COMMENTED


def test_format_0_is_upgraded_with_a_message(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    old = (
        COMMENTED.replace("format: 1        # the format version\n", "")
        .replace("rate_hz: 250", "rate: 250")
        .replace("{name: endEffector_robot, body: Robot", "{name: endEffector_robot, robot: Robot")
    )
    folder = write_project(tmp_path / "old", old)
    doc = ProjectDocument.load(folder)
    assert 0 in MIGRATIONS
    assert doc.migrations == [
        "upgraded from format 0 to 1: added 'format: 1', renamed 'rate' to 'rate_hz', "
        "renamed 'robot' to 'body' in 1 object frame(s)"
    ]
    assert doc.spec.rate_hz == 250 and doc.spec.format == 1
    assert main(["validate", str(folder)]) == 0
    captured = capsys.readouterr()
    assert "upgraded from format 0 to 1" in captured.err and "valid" in captured.out
    assert (folder / "project.yaml").read_text() == old  # nothing written by validate
    doc.save()
    saved = (folder / "project.yaml").read_text()
    assert saved.startswith("# A hand-written project.") and "format: 1" in saved
    assert any(
        line.startswith("rate_hz: 250") and line.endswith("# slower than usual")
        for line in saved.splitlines()
    )
    assert ProjectDocument.load(folder).migrations == []


def test_a_multi_line_flow_list_survives_an_edit_elsewhere(tmp_path: Path) -> None:
    text = COMMENTED.replace(
        "    outputs: [x, y, z, rx, ry, rz]\n",
        "    outputs: [x, y, z,\n              rx, ry, rz]\n",
    )
    folder = write_project(tmp_path / "wrapped", text)
    doc = ProjectDocument.load(folder)
    doc.set(("constraint_controllers", 0, "weights"), 2.0)
    doc.set(("name",), "renamed project")
    changed = diff(text, doc.dumps())
    assert changed == [
        '-name: "commented"   # quoted on purpose',
        '+name: "renamed project" # quoted on purpose',  # the comment keeps its column
        "-    weights: 1.0",
        "+    weights: 2.0",
    ]
    assert doc.spec.name == "renamed project"


def test_appending_to_an_existing_list_keeps_the_rest(tmp_path: Path) -> None:
    text = COMMENTED.replace(
        "    outputs: [x, y, z, rx, ry, rz]\n",
        "    outputs: [x, y, z,\n              rx, ry, rz]\n",
    )
    folder = write_project(tmp_path / "append", text)
    doc = ProjectDocument.load(folder)
    doc.append(("object_frames",), {"name": "table_base", "body": "Table", "segment": "base"})
    changed = diff(text, doc.dumps())
    assert changed == [
        "+  - name: table_base",
        "+    body: Table",
        "+    segment: base",
    ]
    assert [f.name for f in doc.spec.object_frames][-1] == "table_base"
