"""The iTaSC 2.0 Lua configuration: import in a sandbox, and what the sandbox refuses."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from project_helpers import MANUAL_LUA

from studio.cli import main
from studio.project.io import load_project, open_project
from studio.project.lua_config import LuaImportError, import_lua, run_configuration
from studio.run import run_application

ROBOTS = {"Robot": "panda", "Table": "table"}
SEGMENTS = {"Robot.ee": "panda_hand"}


def lua_file(tmp_path: Path, body: str, name: str = "config.lua") -> Path:
    """A configuration whose entry function runs ``body``."""
    path = tmp_path / name
    path.write_text(
        'local L = rtt.Variable("KDL.Frame")\n'
        "return rfsm.simple_state{\nentry=function()\n" + body + "\nend,\n}\n"
    )
    return path


def test_the_manuals_configuration_imports_validates_and_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "manual"
    code = main(
        [
            "import-lua",
            str(MANUAL_LUA),
            "--robots",
            "Robot=panda,Table=table",
            "--segment",
            "Robot.ee=panda_hand",
            "-o",
            str(out),
        ]
    )
    assert code == 0, capsys.readouterr().err
    spec = load_project(out)
    assert [r.name for r in spec.robots] == ["Robot"] and [o.name for o in spec.objects] == [
        "Table"
    ]
    assert spec.objects[0].base.xyz == [1.0, 1.0, 0.0]
    assert [(f.name, f.body, f.segment) for f in spec.object_frames] == [
        ("endEffector_robot", "Robot", "panda_hand"),
        ("top_table", "Table", "top"),
    ]
    (vkc,) = spec.virtual_kinematic_chains
    assert (vkc.name, vkc.o1, vkc.o2, vkc.chain) == (
        "VKC_TraceLine",
        "endEffector_robot",
        "top_table",
        "cartesian",
    )
    (cc,) = spec.constraint_controllers
    assert (cc.name, cc.vkc, cc.priority, cc.active, cc.trajectory) == (
        "CC_TraceLine",
        "VKC_TraceLine",
        1,
        True,
        None,
    )
    assert spec.solver.name == "Solver"
    assert main(["validate", str(out)]) == 0
    report = run_application(open_project(out), 1.0).report
    assert report["finite"]
    worst = max(e["max_error"] for e in report["tasks"]["CC_TraceLine"]["by_unit"].values())
    assert worst < 1e-6  # it holds its start pose (m and rad)
    assert report["loop_closure_residual_max"] < 1e-9 and math.isfinite(report["tick_us"]["max"])


def test_calls_are_recorded_with_their_lines() -> None:
    config = run_configuration(MANUAL_LUA)
    assert [(c.function, c.line) for c in config.calls] == [
        ("addRobot", 15),
        ("addRobot", 16),
        ("addObjectFrame", 20),
        ("addObjectFrame", 21),
        ("addVirtualKinematicChain", 26),
        ("addConstraintController", 30),
        ("addSolver", 33),
    ]


def test_an_unmapped_segment_lists_the_models_links(tmp_path: Path) -> None:
    with pytest.raises(LuaImportError) as raised:
        import_lua(MANUAL_LUA, ROBOTS, tmp_path / "out")
    message = str(raised.value)
    assert f"{MANUAL_LUA}:20: addObjectFrame: 'Robot' has no segment 'ee'" in message
    assert "panda_hand_tcp" in message and "panda_link0" in message
    assert not (tmp_path / "out" / "project.yaml").exists()


def test_missing_robot_models_and_unused_options(tmp_path: Path) -> None:
    with pytest.raises(LuaImportError) as raised:
        import_lua(
            MANUAL_LUA,
            {"Robot": "panda", "Tabel": "table"},
            tmp_path / "out",
            segments={**SEGMENTS, "Robot.tip": "panda_hand"},
        )
    message = str(raised.value)
    assert (
        ":16: addRobot: no model for robot component 'Table': give --robots Table=MODEL" in message
    )
    assert "--robots names Tabel" in message
    assert "--segment Robot.tip matches no addObjectFrame" in message


@pytest.mark.parametrize(
    ("body", "piece"),
    [
        ('os.execute("touch /tmp/itasc_pwned")', "unknown name 'os'"),
        ('local f = io.open("/etc/passwd")', "unknown name 'io'"),
        ('require("os")', "unknown name 'require'"),
        ('load("return 1")()', "unknown name 'load'"),
        ('loadstring("return 1")', "unknown name 'loadstring'"),
        ('dofile("/etc/passwd")', "unknown name 'dofile'"),
        ('loadfile("/etc/passwd")', "unknown name 'loadfile'"),
        ("debug.getinfo(1)", "unknown name 'debug'"),
        ("package.loaded.os.exit()", "unknown name 'package'"),
        ('python.eval("1")', "unknown name 'python'"),
        ("local d = string.dump", ""),  # allowed to read, but nil: nothing to call
        ("addRobotArm('x')", "unknown name 'addRobotArm'"),
        ("while true do end", "instruction limit"),
        ("addRobot(42)", "addRobot: the robot name must be a string, got number"),
        ('error("my own error")', "my own error"),
    ],
)
def test_the_sandbox_refuses_escapes_with_their_line(tmp_path: Path, body: str, piece: str) -> None:
    path = lua_file(tmp_path, body)
    if not piece:
        config = run_configuration(path)
        assert config.calls == []
        return
    with pytest.raises(LuaImportError) as raised:
        run_configuration(path)
    assert f"{path}:4: " in str(raised.value)  # the body is on line 4
    assert piece in str(raised.value)
    assert not Path("/tmp/itasc_pwned").exists()


def test_python_objects_are_unreachable(tmp_path: Path) -> None:
    # a configuration call is a Lua closure; its Python recorder is an upvalue nobody can read
    path = lua_file(tmp_path, "local t = {}\nfor k, v in pairs(_G or {}) do t[k] = v end")
    with pytest.raises(LuaImportError, match="unknown name '_G'"):
        run_configuration(path)


def test_syntax_errors_and_a_missing_state(tmp_path: Path) -> None:
    bad = tmp_path / "bad.lua"
    bad.write_text("addRobot('Robot'\n")
    with pytest.raises(LuaImportError, match=rf"{bad}:\d+: .*expected"):
        run_configuration(bad)
    plain = tmp_path / "plain.lua"
    plain.write_text("local x = 1\n")
    with pytest.raises(LuaImportError, match=r"must return rfsm\.simple_state"):
        run_configuration(plain)


def test_an_existing_project_is_not_overwritten(tmp_path: Path) -> None:
    out = tmp_path / "manual"
    import_lua(MANUAL_LUA, ROBOTS, out, segments=SEGMENTS)
    before = (out / "project.yaml").read_bytes()
    with pytest.raises(LuaImportError, match="exists already"):
        import_lua(MANUAL_LUA, ROBOTS, out, segments=SEGMENTS)
    assert (out / "project.yaml").read_bytes() == before
    import_lua(MANUAL_LUA, ROBOTS, out, segments=SEGMENTS, force=True)


def test_memory_is_bounded(tmp_path: Path) -> None:
    path = lua_file(
        tmp_path, 'local t = {}\nfor i = 1, 100 do t[i] = string.rep("x", 2^24) .. i end'
    )
    with pytest.raises(LuaImportError, match="not enough memory"):
        run_configuration(path)
