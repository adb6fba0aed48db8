"""Custom VKC chains in the project format: ``chain: custom`` with its own joint list."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from types import ModuleType

import numpy as np
import pinocchio as pin
import pytest
from project_helpers import PACKAGE_TARGET, TRACE_LINE, write_project

from studio.cli import main
from studio.project.chains import custom_chain, structural_rank
from studio.project.io import load_project, open_project
from studio.project.schema import Pose, ProjectSpec, VKCSpec
from studio.project.sync import apply_spec
from studio.project.task_io import export_task, import_task
from studio.project.validation import validate_document
from studio.project.yaml_io import ProjectDocument
from studio.spatial import pose_from_xyz_rpy
from studio.tasks.vkc import VirtualKinematicChain


def _vkc_test_helpers() -> ModuleType:
    """tests/studio/tasks/test_vkc.py: its finite-difference and joint-motion helpers."""
    path = Path(__file__).resolve().parents[1] / "tasks" / "test_vkc.py"
    spec = importlib.util.spec_from_file_location("vkc_test_helpers", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


HELPERS = _vkc_test_helpers()

#: The cartesian chain written as a joint list (trace_line's VKC, in YAML).
CARTESIAN_JOINTS = """\
    chain: custom
    joints:
      - {name: x, kind: translation, axis: x}
      - {name: y, kind: translation, axis: y}
      - {name: z, kind: translation, axis: z}
      - {name: rx, kind: rotation, axis: x}   # tool pointing down: rx = pi
      - {name: ry, kind: rotation, axis: y}
      - {name: rz, kind: rotation, axis: z}
"""

#: 7 joints with offsets, negative axes and a tip offset (a redundant chain).
UNUSUAL: list[dict[str, object]] = [
    {"name": "a", "kind": "translation", "axis": "-x",
     "T_before": {"xyz": [0.1, -0.05, 0.2], "rpy": [0.3, -0.2, 0.7]}},
    {"name": "b", "kind": "rotation", "axis": "-y",
     "T_before": {"xyz": [0.0, 0.12, 0.0], "rpy": [0.0, 0.5, 0.0]}},
    {"name": "c", "kind": "translation", "axis": "-z"},
    {"name": "d", "kind": "rotation", "axis": "x", "T_before": {"xyz": [0.05, 0.0, -0.1]}},
    {"name": "e", "kind": "rotation", "axis": "-z"},
    {"name": "f", "kind": "translation", "axis": "y", "T_before": {"rpy": [1.1, 0.0, -0.4]}},
    {"name": "g", "kind": "rotation", "axis": "-x"},
]
UNUSUAL_TIP = {"xyz": [0.0, 0.0, 0.1], "rpy": [0.2, 0.1, -0.3]}


def custom_trace_line(folder: Path) -> Path:
    """A copy of trace_line whose VKC is the cartesian chain as a custom joint list."""
    text = (TRACE_LINE / "project.yaml").read_text()
    assert "    chain: cartesian\n" in text
    return write_project(folder, text.replace("    chain: cartesian\n", CARTESIAN_JOINTS))


# ------------------------------------------------------------------------ the engine
def test_custom_cartesian_equals_the_ready_chain_on_project_ticks(tmp_path: Path) -> None:
    ready = open_project(TRACE_LINE)
    custom = open_project(custom_trace_line(tmp_path / "custom"))
    assert custom.vkcs["VKC_TraceLine"].chain.name == "custom:VKC_TraceLine"
    assert custom.vkcs["VKC_TraceLine"].feature_names == ["x", "y", "z", "rx", "ry", "rz"]
    for _ in range(50):
        ready.tick()
        custom.tick()
        a, b = ready.vkcs["VKC_TraceLine"], custom.vkcs["VKC_TraceLine"]
        np.testing.assert_allclose(b.feature_coordinates, a.feature_coordinates, atol=1e-12, rtol=0)
        np.testing.assert_allclose(b.Jf, a.Jf, atol=1e-12, rtol=0)
        np.testing.assert_allclose(b.H, a.H, atol=1e-10, rtol=0)
    assert abs(abs(float(custom.vkcs["VKC_TraceLine"].feature_coordinates[3])) - np.pi) < 1e-2


def unusual_spec() -> VKCSpec:
    return VKCSpec.model_validate(
        {"name": "VKC_U", "o1": "a", "o2": "b", "joints": UNUSUAL, "tip": UNUSUAL_TIP}
    )


def test_chain_omitted_means_custom() -> None:
    assert unusual_spec().chain == "custom"
    assert VKCSpec(name="V", o1="a", o2="b").chain == "cartesian"


def test_unusual_custom_chain_pose_and_jacobian(tmp_path: Path) -> None:
    definition = custom_chain(unusual_spec())
    assert definition.feature_names == list("abcdefg")
    assert structural_rank(definition) == 6
    vkc = VirtualKinematicChain("VKC_U", *HELPERS.frames(), definition, 0)
    rng = np.random.default_rng(8)
    for _ in range(5):
        chi = rng.uniform(-1.2, 1.2, 7)
        # T_o1_o2 = Π (T_before_i · M_i(χ_i)) · T_tip, from the spec's numbers directly
        T = pin.SE3.Identity()
        for joint, value in zip(definition.joints, chi, strict=True):
            T = T * joint.T_before * HELPERS.joint_motion(joint, float(value))
        T = T * pose_from_xyz_rpy(UNUSUAL_TIP["xyz"], UNUSUAL_TIP["rpy"])
        assert HELPERS.pose_error(vkc.pose(chi), T) < 1e-12
        np.testing.assert_allclose(
            vkc.jacobian(chi), HELPERS.finite_difference_jacobian(vkc, chi), atol=1e-6, rtol=0
        )
    first = definition.joints[0].T_before
    np.testing.assert_allclose(first.translation, [0.1, -0.05, 0.2])
    assert definition.joints[2].T_before.isIdentity()


# ------------------------------------------------------------------------ validation
BAD = """\
format: 1
name: bad_chains
robots:
  - name: Robot
    model: panda
objects:
  - name: Table
    model: table
object_frames:
  - name: ee
    body: Robot
    segment: panda_hand_tcp
  - name: top
    body: Table
    segment: top
virtual_kinematic_chains:
  - name: VKC_Short
    o1: ee
    o2: top
    chain: custom
    joints:
      - {name: x, kind: translation, axis: x}  #! needs at least 6 virtual joints
      - {name: y, kind: translation, axis: y}
      - {name: z, kind: translation, axis: z}
  - name: VKC_Twice
    o1: ee
    o2: top
    joints:
      - {name: x, kind: translation, axis: x}
      - {name: y, kind: translation, axis: y}
      - {name: x, kind: translation, axis: z}  #! joint 3: the name 'x' is already joint 1's
      - {name: rx, kind: rotation, axis: x}
      - {name: ry, kind: rotation, axis: y}
      - {name: rz, kind: rotation, axis: z}
  - name: VKC_Both
    o1: ee
    o2: top
    chain: cylindrical                    #! chain must be 'custom' (or omitted), not the ready
    joints:
      - {name: x, kind: translation, axis: x}
      - {name: y, kind: translation, axis: y}
      - {name: z, kind: translation, axis: z}
      - {name: rx, kind: rotation, axis: x}
      - {name: ry, kind: rotation, axis: y}
      - {name: rz, kind: rotation, axis: z}
  - name: VKC_Kind
    o1: ee
    o2: top
    joints:
      - {name: x, kind: slide, axis: x}   #! 'translation' or 'rotation'
      - {name: y, kind: translation, axis: w}  #! 'x', 'y', 'z', '-x', '-y' or '-z'
      - {name: z, kind: translation, axis: z}
      - {name: rx, kind: rotation, axis: x}
      - {name: ry, kind: rotation, axis: y}
      - {name: rz, kind: rotation, axis: z}
  - name: VKC_Turns
    o1: ee
    o2: top
    chain: custom
    joints:
      - {name: a, kind: rotation, axis: x}  #! Jf has rank 3 < 6
      - {name: b, kind: rotation, axis: y}
      - {name: c, kind: rotation, axis: z}
      - {name: d, kind: rotation, axis: x}
      - {name: e, kind: rotation, axis: y}
      - {name: f, kind: rotation, axis: z}
  - name: VKC_NoJoints
    o1: ee
    o2: top
    chain: custom                         #! needs a joint list
  - name: VKC_Tip
    o1: ee
    o2: top
    chain: cartesian
    tip: {xyz: [0, 0, 0.1]}               #! a tip offset belongs to a custom chain
constraint_controllers:
  - name: CC_Twice
    vkc: VKC_Twice
    outputs: [x]
"""


def test_custom_chain_errors_are_reported_at_their_field(tmp_path: Path) -> None:
    folder = write_project(tmp_path / "bad", BAD)
    issues = validate_document(ProjectDocument.load(folder))
    expected = [
        (number, line.split("#!")[1].strip())
        for number, line in enumerate(BAD.splitlines(), start=1)
        if "#!" in line
    ]
    got = sorted((issue.line, str(issue)) for issue in issues)
    assert len(got) == len(expected), got
    for (line, piece), (got_line, message) in zip(sorted(expected), got, strict=True):
        assert got_line == line and piece in message, (line, piece, got)
    paths = {".".join(map(str, issue.path)) for issue in issues}
    assert "virtual_kinematic_chains.0.joints" in paths
    assert "virtual_kinematic_chains.1.joints.2.name" in paths
    assert "virtual_kinematic_chains.2.chain" in paths
    assert "virtual_kinematic_chains.3.joints.0.kind" in paths


def test_a_ready_chain_parameter_on_a_custom_chain_is_an_error(tmp_path: Path) -> None:
    text = custom_trace_line(tmp_path / "p").joinpath("project.yaml").read_text()
    text = text.replace("    chain: custom\n", "    chain: custom\n    parameters: {radius: 0.1}\n")
    folder = write_project(tmp_path / "p", text)
    (issue,) = validate_document(ProjectDocument.load(folder))
    assert issue.path == ("virtual_kinematic_chains", 0, "parameters")
    assert "takes no parameters (got radius)" in issue.message


def test_the_json_schema_describes_the_joint_list(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    joint = schema["$defs"]["VirtualJointSpec"]["properties"]
    assert joint["kind"]["enum"] == ["translation", "rotation"]
    assert joint["axis"]["enum"] == ["x", "y", "z", "-x", "-y", "-z"]
    assert "[m]" in joint["T_before"]["description"]
    vkc = schema["$defs"]["VKCSpec"]["properties"]
    assert "χf" in vkc["joints"]["description"] and "[rad]" in vkc["tip"]["description"]


# ------------------------------------------------------------------------ the file
def test_yaml_round_trip_keeps_comments_and_order(tmp_path: Path) -> None:
    folder = custom_trace_line(tmp_path / "p")
    text = (folder / "project.yaml").read_text()
    doc = ProjectDocument.load(folder)
    assert doc.dumps() == text
    spec = doc.spec
    assert spec.virtual_kinematic_chains[0].joints is not None
    # edit one joint's offset (a value) and the tip: only those lines change
    edited = spec.model_copy(deep=True)
    vkc = edited.virtual_kinematic_chains[0]
    assert vkc.joints is not None
    vkc.joints[3] = vkc.joints[3].model_copy(
        update={"T_before": Pose(xyz=[0.0, 0.0, 0.01])}
    )
    edited = ProjectSpec.model_validate(edited.model_dump())
    assert apply_spec(doc, edited)
    doc.save()
    after = (folder / "project.yaml").read_text()
    assert "# tool pointing down: rx = pi" in after and after.startswith("# trace_line")
    assert load_project(folder) == edited
    # reorder the joints: the file says the new order, the comments elsewhere stay
    reordered = edited.model_copy(deep=True)
    joints = reordered.virtual_kinematic_chains[0].joints
    assert joints is not None
    joints[0], joints[1] = joints[1], joints[0]
    doc = ProjectDocument.load(folder)
    assert apply_spec(doc, reordered)
    doc.save()
    again = load_project(folder)
    assert again == reordered
    assert [j.name for j in again.virtual_kinematic_chains[0].joints or []][:2] == ["y", "x"]
    assert "# Cartesian chain o1 -> o2" in (folder / "project.yaml").read_text()


def test_a_trace_line_variant_with_a_custom_chain_runs_like_the_ready_one(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = custom_trace_line(tmp_path / "custom")
    reports = {}
    for name, project in (("ready", TRACE_LINE), ("custom", folder)):
        out = tmp_path / f"{name}.json"
        code = main(["run", str(project), "--duration", "2", "--quiet", "--out", str(out)])
        assert code == 0, capsys.readouterr().err
        reports[name] = json.loads(out.read_text())
    ready, custom = (reports[n]["tasks"]["CC_TraceLine"] for n in ("ready", "custom"))
    assert set(custom["by_unit"]) == set(ready["by_unit"]) == {"m", "rad"}
    for unit, errors in custom["by_unit"].items():
        assert errors["rms_error"] == pytest.approx(ready["by_unit"][unit]["rms_error"], rel=1e-6)
        assert errors["max_error"] == pytest.approx(ready["by_unit"][unit]["max_error"], rel=1e-6)
        assert errors["rms_error"] < 1e-4
    assert reports["custom"]["finite"]


def test_a_task_package_carries_the_custom_chain(tmp_path: Path) -> None:
    source = custom_trace_line(tmp_path / "source")
    package = tmp_path / "line.zip"
    export_task(source, "CC_TraceLine", package)
    fresh = write_project(tmp_path / "fresh", PACKAGE_TARGET.format(name="fresh"))
    import_task(fresh, package, name="Line", bind={"o1": "tool", "o2": "desk_top"})
    app = open_project(fresh)
    vkc = app.vkcs["VKC_Line"]
    assert vkc.chain.name == "custom:VKC_Line"
    assert vkc.feature_names == ["x", "y", "z", "rx", "ry", "rz"]


def test_a_new_custom_vkc_is_written_one_joint_per_line(trace_line_copy: Path) -> None:
    doc = ProjectDocument.load(trace_line_copy)
    before = (trace_line_copy / "project.yaml").read_text()
    edited = doc.spec.model_copy(deep=True)
    edited.virtual_kinematic_chains.append(
        VKCSpec.model_validate(
            {"name": "VKC_U", "o1": "endEffector_robot", "o2": "top_table",
             "joints": UNUSUAL, "tip": UNUSUAL_TIP}
        )
    )
    assert apply_spec(doc, edited)
    doc.save()
    text = (trace_line_copy / "project.yaml").read_text()
    assert text.startswith(before.split("\nconstraint_controllers:")[0])  # the rest is kept
    lines = text.splitlines()
    start = lines.index("  - name: VKC_U")
    assert lines[start + 4] == "    joints:"
    rows = lines[start + 5 : start + 12]
    assert all(row.startswith("      - {name: ") for row in rows), rows
    assert "axis: -x" in rows[0] or 'axis: "-x"' in rows[0]
    assert load_project(trace_line_copy) == edited
