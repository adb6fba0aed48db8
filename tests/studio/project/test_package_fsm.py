"""The task FSM of a task package: import installs it into the project's skills, named after
the imported task; it never replaces another task's file, ``--update`` replaces its own, and
a task FSM that does not fit the project undoes the whole import."""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import pytest
import yaml
from project_helpers import PACKAGE_TARGET, TRACE_LINE, snapshot, write_project

from studio.cli import main
from studio.project.io import load_project, open_project
from studio.project.packages import PackageError
from studio.project.task_io import export_task, import_task
from studio.run import run_application
from studio.skills.project import check_project_skills, load_project_skills

#: The line task's FSM in its source project: wait 0.2 s, then trace the line.
TRACE_FSM = """\
# Trace the line once the arm has settled.
format: 1
kind: task
name: Trace
task: CC_TraceLine
states:
  - name: Waiting
    transitions:
      - {after: 0.2, target: Tracing}
  - name: Tracing
    entry:
      - start_generator: {}
      - activate: {task: CC_TraceLine, ramp: 0.1}
monitors:
  - name: on_track
    when: "error(CC_TraceLine) < 0.001 for 0.1 s"
    raise: e_onTrack
    state: Tracing
"""

#: The project of other names, into which the task is imported.
TARGET = PACKAGE_TARGET.format(name="target")

BIND = {"o1": "tool", "o2": "desk_top"}


def _source(folder: Path, fsm: str = TRACE_FSM) -> Path:
    """trace_line with its CC switched off, and a task FSM that switches it on."""
    text = (TRACE_LINE / "project.yaml").read_text()
    text = text.replace("    active: true ", "    active: false")
    project = write_project(folder, text)
    tasks = project / "skills" / "tasks"
    tasks.mkdir(parents=True)
    (tasks / "trace.yaml").write_text(fsm)
    return project


@pytest.fixture
def package(tmp_path: Path) -> Path:
    out = tmp_path / "trace_with_fsm.zip"
    result = export_task(_source(tmp_path / "source"), "CC_TraceLine", out)
    assert result.fsm == "trace.yaml"
    return out


@pytest.fixture
def target(tmp_path: Path) -> Path:
    return write_project(tmp_path / "target", TARGET)


def _import(target: Path, package: Path, *more: str) -> int:
    return main(
        [
            *("import-task", str(target), str(package), "--as", "Line"),
            *("--bind", "o1=tool", "--bind", "o2=desk_top", *more),
        ]
    )


def test_the_package_fsm_is_a_template(package: Path) -> None:
    text = zipfile.ZipFile(package).read("fsm/trace.yaml").decode()
    assert "name: '{task}_Trace'" in text  # each import gets its own FSM name
    assert "task: CC_{task}" in text and "error(CC_{task})" in text
    assert "CC_TraceLine" not in text


def test_import_installs_the_task_fsm_which_validates_and_runs(
    package: Path, target: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert _import(target, package) == 0, capsys.readouterr().err
    out = capsys.readouterr().out
    installed = target / "skills" / "tasks" / "Line.yaml"
    assert f"task FSM installed as {installed}" in out
    assert "no composite-task FSM" in out
    assert not (target / "skills" / "composite_task.yaml").exists()  # none is invented
    fsm = yaml.safe_load(installed.read_text())
    assert fsm["name"] == "Line_Trace" and fsm["task"] == "CC_Line"
    assert fsm["states"][1]["entry"][1] == {"activate": {"task": "CC_Line", "ramp": 0.1}}
    assert fsm["monitors"][0]["when"] == "error(CC_Line) < 0.001 for 0.1 s"
    assert "{task}" not in installed.read_text()
    # the package keeps its template; the project's entry is as before
    assert "task: CC_{task}" in (target / "packages" / "Line" / "fsm" / "trace.yaml").read_text()
    (task,) = load_project(target).tasks
    assert task.name == "Line" and task.package == "packages/Line"

    assert main(["validate", str(target)]) == 0, capsys.readouterr().err
    app = open_project(target)
    assert check_project_skills(target, app, folder=load_project(target).skills) == []
    supervisor = load_project_skills(target, app)
    assert supervisor is not None
    result = run_application(app, 1.0, skills=supervisor, series_rate_hz=app.rate_hz)
    report = result.report
    assert report["finite"]
    trace = [e for e in report["fsm_trace"] if e["machine"] == "Line_Trace"]
    assert any("Waiting" in e["entered"] for e in trace)
    assert [round(e["time"], 6) for e in trace if e["target"] == "Tracing"] == [0.2]
    assert any(e["name"] == "e_onTrack" for e in report["events"])
    assert max(e["max_error"] for e in report["tasks"]["CC_Line"]["by_unit"].values()) < 1e-2
    # the FSM switches the task on (the package's default is off): Wy_global 0 → 1 from 0.2 s
    column = result.series_header.index("CC_Line:wy_global")
    weight = {round(row[0], 6): row[column] for row in result.series}
    assert weight[0.1] == 0.0 and weight[0.25] == pytest.approx(0.5, abs=0.02)
    assert weight[0.5] == 1.0


def test_a_second_import_under_another_name_gets_its_own_fsm(package: Path, target: Path) -> None:
    import_task(target, package, "Line", BIND)
    result = import_task(target, package, "Other", BIND, {"priority": 2})
    assert result.fsm == target / "skills" / "tasks" / "Other.yaml"
    assert result.fsm_status == "installed" and not result.composite
    other = yaml.safe_load(result.fsm.read_text())
    assert (other["name"], other["task"]) == ("Other_Trace", "CC_Other")
    app = open_project(target)
    supervisor = load_project_skills(target, app)
    assert supervisor is not None and {"Line_Trace", "Other_Trace"} <= set(supervisor.machines)


def test_an_fsm_file_of_another_task_is_never_replaced(
    package: Path, trace_line_copy: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    tasks = trace_line_copy / "skills" / "tasks"
    tasks.mkdir(parents=True)
    (tasks / "Line.yaml").write_text(TRACE_FSM)  # the project's own task, CC_TraceLine
    before = snapshot(trace_line_copy)
    code = main(
        [
            *("import-task", str(trace_line_copy), str(package), "--as", "Line"),
            *("--bind", "o1=endEffector_robot", "--bind", "o2=top_table"),
        ]
    )
    err = capsys.readouterr().err
    assert code == 1 and "Traceback" not in err
    assert f"{tasks / 'Line.yaml'} exists and was not installed by task 'Line'" in err
    assert "choose another name with --as" in err
    assert snapshot(trace_line_copy) == before
    # under another name it goes in beside it
    result = import_task(
        trace_line_copy, package, "Line2", {"o1": "endEffector_robot", "o2": "top_table"}
    )
    assert result.fsm == tasks / "Line2.yaml"
    assert (tasks / "Line.yaml").read_text() == TRACE_FSM


def test_update_replaces_the_installed_fsm(package: Path, target: Path, tmp_path: Path) -> None:
    first = import_task(target, package, "Line", BIND)
    installed = target / "skills" / "tasks" / "Line.yaml"
    assert first.fsm == installed and "after: 0.2" in installed.read_text()
    # an unchanged re-import without --update is refused, nothing changes
    before = snapshot(target)
    with pytest.raises(PackageError, match="pass --update"):
        import_task(target, package, "Line", BIND)
    assert snapshot(target) == before

    newer = tmp_path / "newer.zip"
    source = _source(tmp_path / "source2", TRACE_FSM.replace("after: 0.2", "after: 0.5"))
    export_task(source, "CC_TraceLine", newer, version="1.1.0")
    result = import_task(target, newer, "Line", {}, update=True)
    assert result.updated_from == "1.0.0" and result.fsm_status == "replaced"
    assert "after: 0.5" in installed.read_text() and "task: CC_Line" in installed.read_text()
    assert sorted(p.name for p in installed.parent.iterdir()) == ["Line.yaml"]
    app = open_project(target)
    supervisor = load_project_skills(target, app)
    report = run_application(app, 0.6, skills=supervisor).report
    tracing = [e for e in report["fsm_trace"] if e["target"] == "Tracing"]
    assert [round(e["time"], 6) for e in tracing] == [0.5]

    # a version without a task FSM removes the one the task installed
    plain = tmp_path / "plain.zip"
    export_task(TRACE_LINE, "CC_TraceLine", plain, version="1.2.0")
    result = import_task(target, plain, "Line", {}, update=True)
    assert result.fsm_status == "removed" and not installed.exists()
    assert main(["validate", str(target)]) == 0


def test_update_leaves_a_file_it_did_not_install(
    package: Path, target: Path, tmp_path: Path
) -> None:
    plain = tmp_path / "plain.zip"
    export_task(TRACE_LINE, "CC_TraceLine", plain)
    import_task(target, plain, "Line", BIND)  # a version without a task FSM
    tasks = target / "skills" / "tasks"
    tasks.mkdir(parents=True)
    own = TRACE_FSM.replace("CC_TraceLine", "CC_Line").replace("name: Trace", "name: Mine")
    (tasks / "Line.yaml").write_text(own)  # the user wrote it: not the import's
    before = snapshot(target)
    with pytest.raises(PackageError, match="exists and was not installed by task 'Line'"):
        import_task(target, package, "Line", {}, update=True)
    assert snapshot(target) == before
    (tasks / "Line.yaml").rename(tasks / "mine.yaml")  # elsewhere, it still drives CC_Line
    before = snapshot(target)
    with pytest.raises(PackageError, match=r"mine\.yaml already drives CC_Line"):
        import_task(target, package, "Line", {}, update=True)
    assert snapshot(target) == before


def _with_fsm(package: Path, out: Path, text: str) -> Path:
    """``package`` with its task FSM replaced by ``text``."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(package) as source, zipfile.ZipFile(buffer, "w") as archive:
        for name in source.namelist():
            data = text.encode() if name == "fsm/trace.yaml" else source.read(name)
            archive.writestr(name, data)
    out.write_bytes(buffer.getvalue())
    return out


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        # waits for an event that nothing in the project raises (no composite FSM sends it)
        (("after: 0.2", "event: e_go"), "e_go"),
        # a joint the importing project does not have
        (("error(CC_{task}) < 0.001", "joint(Robot.panda_joint1) > 3"), "Robot.panda_joint1"),
        # a CC of the importing project that does not exist
        (("task: CC_{task}, ramp", "task: CC_Missing, ramp"), "CC_Missing"),
    ],
)
def test_a_task_fsm_that_does_not_fit_undoes_the_import(
    package: Path,
    target: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    edit: tuple[str, str],
    message: str,
) -> None:
    text = zipfile.ZipFile(package).read("fsm/trace.yaml").decode()
    assert edit[0] in text
    bad = _with_fsm(package, tmp_path / "bad.zip", text.replace(*edit))
    (target / "project.yaml.bak").write_text("an older version\n")
    before = snapshot(target)
    assert _import(target, bad) == 1
    err = capsys.readouterr().err
    installed = target / "skills" / "tasks" / "Line.yaml"
    assert message in err and str(installed) in err and "Traceback" not in err
    assert "the package's task FSM does not fit this project" in err
    assert snapshot(target) == before  # project.yaml, its backup; no packages/, no skills/
