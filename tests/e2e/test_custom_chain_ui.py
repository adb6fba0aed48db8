"""A custom VKC chain in a real browser: define its joint list in the Add-VKC dialog (with
the client's and the server's validation messages at the joint table), configure, and read
its feature coordinates' live values in the inspector."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

TIMEOUT_MS = 30_000


def feature_value(page: Any, name: str) -> float:
    """The live value of feature coordinate ``name`` shown in the inspector."""
    row = page.get_by_test_id(f"feature-{name}")
    return float(row.locator("td").nth(1).inner_text())


def set_row(dialog: Any, i: int, name: str, kind: str, axis: str, xyz: str = "") -> None:
    dialog.get_by_test_id(f"joint-{i}-name").fill(name)
    dialog.get_by_test_id(f"joint-{i}-kind").select_option(kind)
    dialog.get_by_test_id(f"joint-{i}-axis").select_option(axis)
    dialog.get_by_test_id(f"joint-{i}-xyz").fill(xyz)


@pytest.mark.slow
def test_define_a_custom_chain_and_see_its_feature_coordinates(
    studio: Any, browser: Any, artifacts: Path
) -> None:
    page = browser.new_page(viewport={"width": 1500, "height": 950})
    page.set_default_timeout(TIMEOUT_MS)
    page.goto(studio.url + "/")
    page.locator('[data-tree="cc:CC_TraceLine"]').wait_for()

    page.get_by_test_id("add-vkc").click()
    dialog = page.get_by_test_id("add-vkc-dialog")
    dialog.locator("#add-vkc-name").fill("VKC_Custom")
    dialog.locator("#add-vkc-o1").select_option("endEffector_robot")
    dialog.locator("#add-vkc-o2").select_option("top_table")
    dialog.locator("#add-vkc-chain").select_option("custom")
    table = dialog.get_by_test_id("joint-table")
    table.wait_for()
    dialog.get_by_test_id("joint-cartesian").click()
    assert table.locator(".joint-row").count() == 6
    # five joints: the client says so at the table
    dialog.get_by_test_id("joint-5-remove").click()
    dialog.get_by_test_id("add-submit").click()
    error = dialog.locator('.error[data-field="joints"]')
    error.wait_for()
    assert "at least 6 virtual joints" in error.inner_text()

    # six rotations about one point: only the server can tell (rank of Jf), at the table
    dialog.get_by_test_id("joint-add").click()
    for i, axis in enumerate(["x", "y", "z", "x", "y", "z"]):
        set_row(dialog, i, f"a{i}", "rotation", axis)
    dialog.get_by_test_id("add-submit").click()
    error.get_by_text("rank 3 < 6").wait_for()
    page.screenshot(path=str(artifacts / "custom-chain-01-server-error.png"))

    # the cartesian chain with an offset along o1's x and a negative pitch axis
    set_row(dialog, 0, "x", "translation", "x", "0.1, 0, 0")
    set_row(dialog, 1, "y", "translation", "y")
    set_row(dialog, 2, "z", "translation", "z")
    set_row(dialog, 3, "roll", "rotation", "x")
    set_row(dialog, 4, "pitch", "rotation", "-y")
    set_row(dialog, 5, "yaw", "rotation", "z")
    # reorder: move "yaw" up and back down (the order is the chain's)
    dialog.get_by_label("move joint 6 up").click()
    assert dialog.get_by_test_id("joint-4-name").input_value() == "yaw"
    dialog.get_by_label("move joint 5 down").click()
    assert dialog.get_by_test_id("joint-5-name").input_value() == "yaw"
    page.screenshot(path=str(artifacts / "custom-chain-02-dialog.png"))
    dialog.get_by_test_id("add-submit").click()
    page.locator('[data-tree="vkc:VKC_Custom"]').wait_for()
    assert dialog.count() == 0

    page.get_by_test_id("configure").click()
    page.locator('[data-tree="vkc:VKC_Custom"]').click()
    inspector = page.get_by_test_id("inspector")
    inspector.get_by_test_id("feature-pitch").wait_for()
    # the inspector's definition shows the joint table of the chain
    assert inspector.get_by_test_id("joint-table").locator(".joint-row").count() == 6
    assert inspector.get_by_test_id("joint-0-xyz").input_value() == "0.1, 0, 0"
    page.screenshot(path=str(artifacts / "custom-chain-03-inspector.png"))

    # its values are those of trace_line's cartesian VKC between the same frames, moved
    # by the offset (x − 0.1) and with the pitch axis turned (−ry)
    features = studio.session.frame.snapshot.features
    ready, custom = features["VKC_TraceLine"], features["VKC_Custom"]
    assert abs(custom[0] - (ready[0] - 0.1)) < 1e-9
    assert abs(custom[4] + ready[4]) < 1e-9
    shown = {n: feature_value(page, n) for n in ("x", "y", "z", "roll", "pitch", "yaw")}
    for i, name in enumerate(shown):
        assert abs(shown[name] - custom[i]) <= 1e-3 * max(1.0, abs(custom[i])), (name, shown)
    assert abs(abs(shown["roll"]) - 3.1416) < 1e-3
    def unit(name: str) -> str:
        return str(page.get_by_test_id(f"feature-{name}").locator("td").nth(2).inner_text())

    assert unit("x") == "m" and unit("yaw") == "rad"

    # edit the chain in the inspector (yaw about -z), save: the file holds the joint list
    inspector.get_by_test_id("joint-5-axis").select_option("-z")
    inspector.get_by_test_id("joint-0-xyz").click()
    inspector.get_by_test_id("joint-0-xyz").press("Enter")
    page.get_by_test_id("unsaved").wait_for()
    page.locator("body").click(position={"x": 5, "y": 940})
    page.keyboard.press("Control+s")
    save = page.get_by_test_id("save-dialog")
    save.get_by_test_id("save-diff").wait_for()
    added = "\n".join(save.get_by_test_id("save-diff").locator(".diff-add").all_inner_texts())
    assert "VKC_Custom" in added and "joints" in added and "-z" in added
    save.get_by_test_id("confirm-save").click()
    save.wait_for(state="detached")
    page.wait_for_function("() => !document.title.startsWith('●')")
    data = yaml.safe_load((studio.project_dir / "project.yaml").read_text())
    vkc = next(v for v in data["virtual_kinematic_chains"] if v["name"] == "VKC_Custom")
    assert vkc["chain"] == "custom" and "parameters" not in vkc
    assert [j["name"] for j in vkc["joints"]] == ["x", "y", "z", "roll", "pitch", "yaw"]
    assert vkc["joints"][0]["T_before"]["xyz"] == [0.1, 0, 0]
    assert vkc["joints"][0]["T_before"].get("rpy", [0, 0, 0]) == [0, 0, 0]
    assert "T_before" not in vkc["joints"][1]
    assert vkc["joints"][4]["axis"] == "-y" and vkc["joints"][5]["axis"] == "-z"
    text = (studio.project_dir / "project.yaml").read_text()
    assert "# trace_line: the example configuration" in text
    page.close()


def test_a_checkbox_in_the_inspector_edits_the_draft_at_once(
    studio: Any, browser: Any, artifacts: Path
) -> None:
    """A check box (or select) in the Definition form commits on change, with the value just
    chosen, not the one before it (no need to leave the form first)."""
    page = browser.new_page(viewport={"width": 1500, "height": 950})
    page.set_default_timeout(TIMEOUT_MS)
    page.goto(studio.url + "/")
    page.locator('[data-tree="cc:CC_TraceLine"]').click()
    inspector = page.locator("aside.inspector")
    box = inspector.locator('input[data-option="rz"]')
    box.wait_for()
    assert box.is_checked()
    box.uncheck()
    # focus stays on the check box: the draft changed on the change itself
    page.get_by_test_id("unsaved").wait_for()
    page.keyboard.press("Control+s")
    save = page.get_by_test_id("save-dialog")
    save.get_by_test_id("save-diff").wait_for()
    removed = "\n".join(save.get_by_test_id("save-diff").locator(".diff-del").all_inner_texts())
    added = "\n".join(save.get_by_test_id("save-diff").locator(".diff-add").all_inner_texts())
    assert "rz" in removed and "rz" not in added, (removed, added)
    page.close()
