"""Task packages: export, import, updates, and the safety rules for strangers' zips."""

from __future__ import annotations

import hashlib
import io
import stat
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from project_helpers import PACKAGE_TARGET, TRACE_LINE, snapshot, write_project

from studio.cli import main
from studio.project.io import load_project, open_project
from studio.project.packages import MAX_ENTRIES, PackageError, read_package_zip
from studio.project.task_io import export_task, import_task
from studio.project.validation import validate_document
from studio.project.yaml_io import ProjectDocument
from studio.run import run_application

FRESH = PACKAGE_TARGET.format(name="fresh")


@pytest.fixture
def package(tmp_path: Path) -> Path:
    out = tmp_path / "trace_line_task.zip"
    export_task(TRACE_LINE, "CC_TraceLine", out)
    return out


@pytest.fixture
def fresh(tmp_path: Path) -> Path:
    return write_project(tmp_path / "fresh", FRESH)


def test_export_writes_the_layout(package: Path) -> None:
    with zipfile.ZipFile(package) as archive:
        names = set(archive.namelist())
        manifest = yaml.safe_load(archive.read("task.yaml"))
        schema = __import__("json").loads(archive.read("params/schema.json"))
        defaults = yaml.safe_load(archive.read("params/defaults.yaml"))
    assert names == {"task.yaml", "params/defaults.yaml", "params/schema.json", "README.md"}
    assert manifest["name"] == "TraceLine" and manifest["version"] == "1.0.0"
    assert set(manifest["roles"]) == {"o1", "o2"}
    assert manifest["vkc"] == {
        "name": "VKC_{task}",
        "o1": "o1",
        "o2": "o2",
        "chain": "cartesian",
        "parameters": {},
    }
    (cc,) = manifest["constraint_controllers"]
    assert cc["name"] == "CC_{task}" and cc["trajectory"]["type"] == "line"
    text = package.read_bytes()
    for scene_name in (b"endEffector_robot", b"top_table", b"Robot", b"Table"):
        assert scene_name not in zipfile.ZipFile(package).read("task.yaml")
    assert text  # the zip itself is deterministic:
    again = package.with_name("again.zip")
    export_task(TRACE_LINE, "VKC_TraceLine", again)
    assert again.read_bytes() == package.read_bytes()
    assert defaults["kp"] == 10.0
    kp = schema["properties"]["kp"]
    assert kp["minimum"] == 0 and kp["x-unit"] == "1/s" and kp["description"]
    assert schema["properties"]["trajectory.speed"]["x-unit"].startswith("m/s")


def test_export_import_into_a_fresh_project_and_run(
    package: Path, fresh: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(
        [
            "import-task",
            str(fresh),
            str(package),
            "--as",
            "Line",
            "--bind",
            "o1=tool",
            "--bind",
            "o2=desk_top",
            "--set",
            "kp=8",
        ]
    )
    assert code == 0, capsys.readouterr().err
    assert "VKC_Line, CC_Line" in capsys.readouterr().out
    text = (fresh / "project.yaml").read_text()
    assert text.startswith(FRESH)  # the user's text is kept; the task is appended
    spec = load_project(fresh)
    (task,) = spec.tasks
    assert (task.name, task.package, task.version) == ("Line", "packages/Line", "1.0.0")
    assert task.bind == {"o1": "tool", "o2": "desk_top"} and task.set == {"kp": 8}
    app = open_project(fresh)
    assert app.ccs["CC_Line"].vkc is app.vkcs["VKC_Line"]
    assert app.vkcs["VKC_Line"].o1.name == "tool"
    report = run_application(app, 2.0).report
    assert report["finite"]
    assert max(e["max_error"] for e in report["tasks"]["CC_Line"]["by_unit"].values()) < 1e-3
    assert main(["validate", str(fresh)]) == 0
    assert "1 package task" in capsys.readouterr().out


def test_reimport_needs_update_and_updates_explicitly(
    package: Path, fresh: Path, tmp_path: Path
) -> None:
    import_task(fresh, package, "Line", {"o1": "tool", "o2": "desk_top"})
    before = snapshot(fresh)
    with pytest.raises(PackageError, match=r"already imported .* pass --update"):
        import_task(fresh, package, "Line", {"o1": "tool", "o2": "desk_top"})
    assert snapshot(fresh) == before
    newer = tmp_path / "newer.zip"
    export_task(TRACE_LINE, "CC_TraceLine", newer, version="1.1.0")
    result = import_task(fresh, newer, "Line", {}, {"trajectory.speed": 0.05}, update=True)
    assert result.updated_from == "1.0.0" and result.version == "1.1.0"
    (task,) = load_project(fresh).tasks
    assert task.version == "1.1.0" and task.bind == {"o1": "tool", "o2": "desk_top"}
    assert open_project(fresh).ccs["CC_Line"] is not None


@pytest.mark.parametrize(
    ("bind", "values", "message"),
    [
        ({"o1": "tool"}, {}, "bind must give the roles o1 and o2"),
        ({"o1": "tool", "o2": "nowhere"}, {}, "unknown object frame 'nowhere'"),
        ({"o1": "tool", "o2": "desk_top"}, {"kp": -1.0}, "'kp' must be >= 0"),
        ({"o1": "tool", "o2": "desk_top"}, {"gain": 1.0}, "unknown parameter 'gain'"),
        ({"o1": "tool", "o2": "desk_top"}, {"priority": 1.5}, "'priority' must be integer"),
    ],
)
def test_bad_bindings_and_parameters_are_refused(
    package: Path, fresh: Path, bind: dict[str, str], values: dict[str, float], message: str
) -> None:
    before = snapshot(fresh)
    with pytest.raises(PackageError, match=message):
        import_task(fresh, package, "Line", bind, values)
    assert snapshot(fresh) == before


def test_a_name_clash_is_refused(package: Path, trace_line_copy: Path) -> None:
    before = snapshot(trace_line_copy)
    with pytest.raises(PackageError, match="VKC_TraceLine, which the project has already"):
        import_task(
            trace_line_copy, package, "TraceLine", {"o1": "endEffector_robot", "o2": "top_table"}
        )
    assert snapshot(trace_line_copy) == before


def test_export_refuses_an_unknown_task(trace_line_copy: Path, tmp_path: Path) -> None:
    # joint outputs no longer refuse an export: they become the role robot
    # (tests/studio/project/test_robot_role.py)
    with pytest.raises(PackageError, match="no task 'CC_Nope'"):
        export_task(trace_line_copy, "CC_Nope", tmp_path / "x.zip")
    assert not (tmp_path / "x.zip").exists()


def test_the_cli_exports_a_cc_on_joints_only(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    joint_cc = "  - name: CC_Joint\n    priority: 2\n    outputs: [Robot.panda_joint1]\n"
    text = (TRACE_LINE / "project.yaml").read_text()
    text = text.replace("solver:\n", joint_cc + "    kp: 1.0\n\nsolver:\n")
    folder = write_project(tmp_path / "joints", text)
    assert main(["export-task", str(folder), "CC_Joint", "-o", str(tmp_path / "j.zip")]) == 0
    out = capsys.readouterr().out
    assert "Joint" in out
    assert read_package_zip(tmp_path / "j.zip").roles == ("robot",)


def test_the_task_fsm_travels_with_the_package(trace_line_copy: Path, tmp_path: Path) -> None:
    tasks = trace_line_copy / "skills" / "tasks"
    tasks.mkdir(parents=True)
    (tasks / "trace.yaml").write_text(
        "format: 1\nkind: task\nname: Trace\ntask: CC_TraceLine\nstates:\n  - name: Waiting\n"
    )
    out = tmp_path / "with_fsm.zip"
    result = export_task(trace_line_copy, "CC_TraceLine", out)
    assert result.fsm == "trace.yaml"
    fsm = zipfile.ZipFile(out).read("fsm/trace.yaml").decode()
    assert "task: CC_{task}" in fsm
    (tasks / "trace.yaml").write_text(
        "format: 1\nkind: task\nname: Trace\ntask: CC_TraceLine  # on top_table\nstates:\n"
        "  - name: Waiting\nmonitors:\n  - name: far\n"
        '    when: "joint(Robot.panda_joint1) > 3.0"\n    raise: e_far\n'
    )
    with pytest.raises(PackageError, match="refers to Robot, panda_joint1 of the scene"):
        export_task(trace_line_copy, "CC_TraceLine", out)


# ================================================================= malicious packages
def _zip(entries: list[tuple[zipfile.ZipInfo | str, bytes]]) -> bytes:
    buffer = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # zipfile warns about duplicate names
        with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as archive:
            for info, data in entries:
                archive.writestr(info, data)
    return buffer.getvalue()


def _valid_entries(package: Path) -> list[tuple[zipfile.ZipInfo | str, bytes]]:
    with zipfile.ZipFile(package) as archive:
        return [(name, archive.read(name)) for name in archive.namelist()]


def _link(name: str, target: str) -> tuple[zipfile.ZipInfo, bytes]:
    info = zipfile.ZipInfo(name)
    info.external_attr = (stat.S_IFLNK | 0o777) << 16
    return info, target.encode()


MALICIOUS: dict[str, tuple[object, str]] = {
    "traversal": ([("../../evil.yaml", b"x: 1")], "path traversal"),
    "nested traversal": ([("params/../../evil.yaml", b"x: 1")], "path traversal"),
    "absolute": ([("/etc/evil.yaml", b"x: 1")], "absolute paths are not allowed"),
    "drive": ([("C:/evil.yaml", b"x: 1")], "absolute paths are not allowed"),
    "link": ([_link("params/defaults.yaml", "/etc/passwd")], "links are not allowed"),
    "duplicate": ([("README.md", b"again")], "duplicate entry"),
    "too big": ([("params/big.txt", b"\0" * (10 * 1024 * 1024 + 1))], "more than 10 MB unpacked"),
    "too many": ([(f"params/p{i}.txt", b"") for i in range(MAX_ENTRIES)], f"at most {MAX_ENTRIES}"),
    "code": (
        [("fsm/hook.py", b"import os\nos.system('touch /tmp/pwned')\n")],
        "not part of a task package",
    ),
    "unknown folder": ([("src/vkc.cpp", b"int main(){}")], "not part of a task package"),
}


@pytest.mark.parametrize("case", list(MALICIOUS))
def test_malicious_packages_are_rejected_and_leave_the_project_untouched(
    case: str, package: Path, fresh: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    extra, message = MALICIOUS[case]
    bad = tmp_path / f"{case.replace(' ', '_')}.zip"
    bad.write_bytes(_zip([*_valid_entries(package), *extra]))  # type: ignore[misc]
    before = snapshot(fresh)
    with pytest.raises(PackageError, match=message):
        read_package_zip(bad)
    code = main(
        [
            "import-task",
            str(fresh),
            str(bad),
            "--as",
            "Line",
            "--bind",
            "o1=tool",
            "--bind",
            "o2=desk_top",
        ]
    )
    err = capsys.readouterr().err
    assert code == 1 and message in err and "Traceback" not in err
    assert snapshot(fresh) == before
    assert not (tmp_path.parent / "evil.yaml").exists()


def test_not_a_zip_and_a_bad_manifest(fresh: Path, tmp_path: Path, package: Path) -> None:
    junk = tmp_path / "junk.zip"
    junk.write_bytes(b"not a zip at all")
    with pytest.raises(PackageError, match="not a readable zip file"):
        import_task(fresh, junk, "Line", {"o1": "tool", "o2": "desk_top"})
    entries = [(n, d) for n, d in _valid_entries(package) if n != "task.yaml"]
    broken = tmp_path / "broken.zip"
    broken.write_bytes(_zip([*entries, ("task.yaml", b"name: X\nversion: one\n")]))
    with pytest.raises(PackageError, match=r"task\.yaml: "):
        import_task(fresh, broken, "Line", {"o1": "tool", "o2": "desk_top"})
    tagged = tmp_path / "tagged.zip"
    tagged.write_bytes(
        _zip([*entries, ("task.yaml", b"name: !!python/object/apply:os.system [id]\n")])
    )
    with pytest.raises(PackageError, match="not valid YAML"):
        import_task(fresh, tagged, "Line", {"o1": "tool", "o2": "desk_top"})
    assert snapshot(fresh) == {"project.yaml": hashlib.sha256(FRESH.encode()).hexdigest()}


def test_validation_reports_broken_package_tasks_at_their_line(package: Path, fresh: Path) -> None:
    import_task(fresh, package, "Line", {"o1": "tool", "o2": "desk_top"})
    path = fresh / "project.yaml"
    path.write_text(path.read_text().replace("o2: desk_top", "o2: desk_bottom"))
    (issue,) = validate_document(ProjectDocument.load(fresh))
    assert "unknown object frame 'desk_bottom'" in issue.message
    line = path.read_text().splitlines()[issue.line - 1]
    assert line[issue.column - 1 :].startswith("desk_bottom")
    path.write_text(path.read_text().replace("package: packages/Line", "package: packages/Gone"))
    issues = validate_document(ProjectDocument.load(fresh))
    assert any("package folder not found" in i.message for i in issues)
    assert np.isfinite(len(issues))


def test_a_second_task_is_appended_as_text(package: Path, fresh: Path) -> None:
    import_task(fresh, package, "Line", {"o1": "tool", "o2": "desk_top"})
    first = (fresh / "project.yaml").read_text()
    import_task(fresh, package, "Other", {"o1": "tool", "o2": "desk_top"}, {"priority": 2})
    second = (fresh / "project.yaml").read_text()
    assert second.startswith(first)
    assert second[len(first) :] == (
        '  - name: Other\n    package: packages/Other\n    version: "1.0.0"\n'
        "    bind: {o1: tool, o2: desk_top}\n    set: {priority: 2}\n"
    )
    assert (fresh / "project.yaml.bak").read_text() == first
    app = open_project(fresh)
    assert app.ccs["CC_Other"].priority == 2


def test_a_package_folder_name_the_file_system_refuses_is_a_package_error(
    package: Path, fresh: Path
) -> None:
    """A name longer than the file system allows (found by the API's property test: a
    500 from ``Path.is_dir``) is reported at its line like a missing folder."""
    import_task(fresh, package, "Line", {"o1": "tool", "o2": "desk_top"})
    path = fresh / "project.yaml"
    path.write_text(path.read_text().replace("package: packages/Line",
                                             "package: packages/" + "L" * 300))
    issues = validate_document(ProjectDocument.load(fresh))
    assert any("package folder" in i.message and "too long" in i.message.lower()
               for i in issues), [i.message for i in issues]
