"""import-lua invents nothing silently: every assumed value is written as a comment and
printed, and options choose them (--vkc NAME=CHAIN, --kp, --inactive)."""

from __future__ import annotations

from pathlib import Path

import pytest
from project_helpers import MANUAL_LUA

from studio.cli import main
from studio.project.io import load_project
from studio.project.lua_config import ImportChoices, LuaImportError, import_lua_project

ROBOTS = {"Robot": "panda", "Table": "table"}
SEGMENTS = {"Robot.ee": "panda_hand"}


def test_defaults_are_listed_in_the_file_and_printed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "manual"
    code = main(["import-lua", str(MANUAL_LUA), "--robots", "Robot=panda,Table=table",
                 "--segment", "Robot.ee=panda_hand", "-o", str(out)])
    assert code == 0, capsys.readouterr().err
    printed = capsys.readouterr().out
    text = (out / "project.yaml").read_text()
    for piece in ("VKC VKC_TraceLine chain: cartesian", "CC CC_TraceLine kp: 10",
                  "CC CC_TraceLine active: true", "solver type: wdls", "rate_hz: 500"):
        assert piece in printed
    header = text.split("\nformat:")[0]
    for piece in ("VKC_TraceLine chain: cartesian  [--vkc VKC_TraceLine=CHAIN]",
                  "CC_TraceLine kp: 10  [--kp VALUE]", "CC_TraceLine active: true  [--inactive]",
                  "solver type: wdls"):
        assert piece in header and all(line.startswith("#") for line in header.splitlines())


def test_options_choose_and_are_then_not_assumed(tmp_path: Path) -> None:
    choices = ImportChoices(chains={"VKC_TraceLine": "cartesian"}, kp=4.5, active=False)
    result = import_lua_project(MANUAL_LUA, ROBOTS, tmp_path / "p", segments=SEGMENTS,
                                choices=choices)
    spec = load_project(tmp_path / "p")
    (cc,) = spec.constraint_controllers
    assert cc.kp == 4.5 and cc.active is False
    assumed = {a.what for a in result.assumptions}
    assert "CC CC_TraceLine kp" not in assumed and "CC CC_TraceLine active" not in assumed
    assert "VKC VKC_TraceLine chain" not in assumed and "solver type" in assumed


def test_the_command_line_options(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "manual"
    code = main(["import-lua", str(MANUAL_LUA), "--robots", "Robot=panda,Table=table",
                 "--segment", "Robot.ee=panda_hand", "--kp", "3", "--inactive",
                 "--vkc", "VKC_TraceLine=cartesian", "-o", str(out)])
    assert code == 0, capsys.readouterr().err
    (cc,) = load_project(out).constraint_controllers
    assert (cc.kp, cc.active) == (3.0, False)
    assert "kp: 10" not in capsys.readouterr().out


def test_a_vkc_option_the_file_does_not_have(tmp_path: Path) -> None:
    with pytest.raises(LuaImportError, match="--vkc VKC_Other matches no"):
        import_lua_project(MANUAL_LUA, ROBOTS, tmp_path / "p", segments=SEGMENTS,
                           choices=ImportChoices(chains={"VKC_Other": "cartesian"}))
    assert not (tmp_path / "p" / "project.yaml").exists()


def test_a_urdf_outside_the_project_is_refused(tmp_path: Path) -> None:
    outside = tmp_path / "arm.urdf"
    outside.write_text("<robot name='arm'/>")
    with pytest.raises(LuaImportError, match="must lie inside the project folder"):
        import_lua_project(MANUAL_LUA, {"Robot": str(outside), "Table": "table"},
                           tmp_path / "p", segments=SEGMENTS)
