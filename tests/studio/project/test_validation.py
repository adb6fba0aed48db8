"""Validation: every problem at once, each at file:line:column, and the CLI around it."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from project_helpers import PROJECTS, TRACE_LINE, write_project

from studio.cli import main
from studio.project.errors import ProjectValidationError
from studio.project.io import load_project, open_project
from studio.project.validation import validate_document
from studio.project.yaml_io import ProjectDocument

EXAMPLES = sorted(p.parent for p in PROJECTS.glob("*/project.yaml"))

#: A project with one problem of every kind; ``#!`` marks the line each error must be on,
#: followed by a piece of the expected message.
BROKEN = """\
format: 1
name: broken
rate_hz: 500
robots:
  - name: Robot
    model: panda
    q: [0.0, 0.0]                         #! needs 7 values
  - name: Other
    model: missing/arm.urdf               #! URDF file not found
objects:
  - name: Table
    model: table
    parameters: {size: [0.6, 0.8], height: 0.3}
  - name: Robot                           #! duplicate name 'Robot'
    model: box
  - name: Barrel
    model: barrel
    colour: red                           #! unknown key
object_frames:
  - name: ee
    body: Robot
    segment: ee                           #! has no segment 'ee'
  - name: top
    body: Table
    segment: top
  - name: floor
    body: Nobody                          #! unknown robot or object 'Nobody'
    segment: base
  - name: top                             #! duplicate object frame 'top'
    body: Table
    segment: top
virtual_kinematic_chains:
  - name: VKC_A
    o1: top
    o2: topp                              #! unknown object frame 'topp'
  - name: VKC_B
    o1: top
    o2: ee
    chain: helix                          #! unknown chain 'helix'
  - name: VKC_C
    o1: top
    o2: ee
constraint_controllers:
  - name: CC_NaN
    vkc: VKC_C
    kp: .nan                              #! not NaN
  - name: CC_Negative
    vkc: VKC_C
    weights: -1.0                         #! must not be negative
  - name: CC_Output
    vkc: VKC_C
    outputs: [x, y, w]                    #! unknown output 'w'
  - name: CC_NoVKC
    vkc: VKC_X                            #! unknown VKC 'VKC_X'
  - name: CC_Length
    vkc: VKC_C
    outputs: [x, y]
    kp: [1.0, 2.0, 3.0]                   #! needs one value or 2
  - name: CC_Trajectory
    vkc: VKC_C
    outputs: [x]
    trajectory: {type: line, start: [0.0, 1.0], end: [1.0], speed: 0.1}   #! trajectory
solver:
  type: wdls
  gain: 3                                 #! unknown key
"""


def expected_errors(text: str) -> list[tuple[int, str]]:
    """(line, message piece) of every ``#!`` marker."""
    found = []
    for number, line in enumerate(text.splitlines(), start=1):
        if "#!" in line:
            found.append((number, line.split("#!", 1)[1].strip()))
    return found


@pytest.mark.parametrize("project", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_every_example_project_validates(project: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert validate_document(ProjectDocument.load(project), build=True) == []
    assert main(["validate", str(project)]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1 and "valid (format 1;" in out


def test_every_kind_of_error_is_reported_at_its_line(tmp_path: Path) -> None:
    folder = write_project(tmp_path / "broken", BROKEN)
    issues = validate_document(ProjectDocument.load(folder))
    expected = expected_errors(BROKEN)
    got = [(issue.line, str(issue)) for issue in issues]
    for line, piece in expected:
        assert any(at == line and piece in text for at, text in got), (line, piece, got)
    assert len(issues) == len(expected), got
    assert all(issue.column >= 1 for issue in issues)


def test_the_cli_prints_every_error_as_file_line_column(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = write_project(tmp_path / "broken", BROKEN)
    assert main(["validate", str(folder)]) == 1
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert "Traceback" not in captured.err
    assert (
        lines[-1] == f"error: {len(expected_errors(BROKEN))} problems in {folder / 'project.yaml'}"
    )
    pattern = re.compile(rf"^{re.escape(str(folder / 'project.yaml'))}:\d+:\d+: .+")
    assert all(pattern.match(line) for line in lines[:-1]), lines
    assert len(lines) - 1 == len(expected_errors(BROKEN))


def test_load_project_raises_all_issues(tmp_path: Path) -> None:
    folder = write_project(tmp_path / "broken", BROKEN)
    with pytest.raises(ProjectValidationError) as raised:
        load_project(folder)
    assert raised.value.count == len(expected_errors(BROKEN))


def test_a_column_points_at_the_value(trace_line_copy: Path) -> None:
    path = trace_line_copy / "project.yaml"
    text = path.read_text().replace("kp: 10.0", "kp: -10.0")
    path.write_text(text)
    (issue,) = validate_document(ProjectDocument.load(trace_line_copy))
    line = text.splitlines()[issue.line - 1]
    assert line[issue.column - 1 :].startswith("-10.0")
    assert str(issue).startswith(
        f"{path}:{issue.line}:{issue.column}: constraint_controllers.0.kp:"
    )


@pytest.mark.parametrize(
    ("replace", "by", "piece"),
    [
        ("rate_hz: 500", "rate_hz: 500\nrate_hz: 400", "duplicate key"),
        ("name: trace_line", "name: [trace_line", "not valid YAML"),
        ("format: 1", "format: 7", "format 7 is newer"),
    ],
)
def test_file_level_errors_have_a_position(
    trace_line_copy: Path, capsys: pytest.CaptureFixture[str], replace: str, by: str, piece: str
) -> None:
    path = trace_line_copy / "project.yaml"
    path.write_text(path.read_text().replace(replace, by, 1))
    assert main(["validate", str(trace_line_copy)]) == 1
    err = capsys.readouterr().err
    assert piece in err
    assert re.search(rf"{re.escape(str(path))}:\d+:\d+: ", err)
    assert "Traceback" not in err


def test_missing_file_and_missing_key(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", str(tmp_path)]) == 1
    assert "no project file" in capsys.readouterr().err
    write_project(tmp_path, "format: 1\nrobots: []\n")
    assert main(["validate", str(tmp_path)]) == 1
    assert f"{tmp_path / 'project.yaml'}:1:1: missing key 'name'" in capsys.readouterr().err


def test_a_build_error_is_placed_at_the_component(trace_line_copy: Path) -> None:
    # the solver's constructor rejects an option that the schema cannot know
    path = trace_line_copy / "project.yaml"
    path.write_text(path.read_text().replace("  type: wdls", "  type: wdls\n  options: {bogus: 1}"))
    issues = validate_document(ProjectDocument.load(trace_line_copy), build=True)
    assert len(issues) == 1 and issues[0].line > 1
    assert "bogus" in issues[0].message


def test_run_validates_first(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder = write_project(tmp_path / "broken", BROKEN)
    assert main(["run", str(folder), "--duration", "0.1"]) == 1
    err = capsys.readouterr().err
    assert len(err.splitlines()) == len(expected_errors(BROKEN)) + 1
    assert "Traceback" not in err


def test_open_project_without_a_document_still_names_every_problem(trace_line_copy: Path) -> None:
    path = trace_line_copy / "project.yaml"
    path.write_text(
        path.read_text()
        .replace("o2: top_table", "o2: nowhere")
        .replace("segment: top ", "segment: up ")
    )
    with pytest.raises(ProjectValidationError) as raised:
        open_project(trace_line_copy)
    messages = [issue.message for issue in raised.value.issues]
    assert any("unknown object frame 'nowhere'" in m for m in messages)
    assert any("has no segment 'up'" in m for m in messages)


def test_schema_command_prints_the_json_schema(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert schema["$schema"].startswith("https://json-schema.org/")
    properties = schema["properties"]
    for key in (
        "format",
        "robots",
        "objects",
        "object_frames",
        "virtual_kinematic_chains",
        "constraint_controllers",
        "tasks",
        "solver",
        "rate_hz",
        "skills",
    ):
        assert key in properties
    assert "uncertainty" in schema["$defs"]["ObjectSpec"]["properties"]
    assert schema["$defs"]["ProjectSpec" if "ProjectSpec" in schema["$defs"] else "CCSpec"]


def test_examples_with_skills_are_checked(tmp_path: Path) -> None:
    source = PROJECTS / "laser_tracing"
    if not (source / "skills" / "composite_task.yaml").is_file():
        pytest.skip("no example project with skills")
    import shutil

    copy = tmp_path / "laser_tracing"
    shutil.copytree(source, copy)
    composite = copy / "skills" / "composite_task.yaml"
    composite.write_text(composite.read_text() + "\nbogus_key: 1\n")
    issues = validate_document(ProjectDocument.load(copy), build=True)
    assert issues and all(issue.file.endswith("composite_task.yaml") for issue in issues)
    assert all(issue.line > 0 for issue in issues)


def test_trace_line_is_untouched_by_validation() -> None:
    before = (TRACE_LINE / "project.yaml").read_bytes()
    validate_document(ProjectDocument.load(TRACE_LINE), build=True)
    assert (TRACE_LINE / "project.yaml").read_bytes() == before
    assert not (TRACE_LINE / "project.yaml.bak").exists()


def test_an_item_with_a_bad_value_still_has_its_references_checked(trace_line_copy: Path) -> None:
    path = trace_line_copy / "project.yaml"
    text = (
        path.read_text()
        .replace("kp: 10.0", "kp: .nan")
        .replace("    vkc: VKC_TraceLine\n", "    vkc: VKC_Traceline\n")
    )
    path.write_text(text)
    messages = sorted(str(i) for i in validate_document(ProjectDocument.load(trace_line_copy)))
    assert len(messages) == 2
    assert "constraint_controllers.0.kp: must be a number, not NaN" in messages[1]
    assert "constraint_controllers.0.vkc: unknown VKC 'VKC_Traceline'" in messages[0]
