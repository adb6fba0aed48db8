"""The studio in a real browser, issue 8's second round: the draft follows the 3D view's gizmo
(and numbers move the run), a range CC made with the form, a rename that keeps the run
going, per-output setpoint sliders, the save dialog's text diff, and opening another project
and creating a new one. One server (``studio_root``: trace_line in a projects root beside
keep_distance) for the module; the tests run in order."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest
import yaml

from backend.edits import set_frame_world_pose
from backend.runner import Runner
from backend.viewer import structure_key

TIMEOUT_MS = 90_000  # the machine is shared: generous, these are not speed checks

SET_RANGE = """(el, v) => {
  const setter = Object.getOwnPropertyDescriptor(HTMLInputElement.prototype, 'value').set;
  setter.call(el, String(v));
  el.dispatchEvent(new Event('input', {bubbles: true}));
}"""


def numbers(text: str) -> list[float]:
    return [float(x) for x in text.replace(",", " ").split()]


def wait_until(predicate: Any, what: str, timeout_s: float = 20.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


def open_page(studio: Any, browser: Any) -> Any:
    page = browser.new_page(viewport={"width": 1500, "height": 950})
    page.set_default_timeout(TIMEOUT_MS)
    page.goto(studio.url + "/")
    page.locator('[data-tree="cc:CC_TraceLine"], [data-tree="cc:CC_Line"]').first.wait_for()
    return page


def drag_step(frame: str, dx: float) -> Any:
    """What one pose of a gizmo drag in the 3D view sends: the frame placed in the world."""

    def action(runner: Runner) -> Any:
        T = runner.app.scene.object_frames[frame].T_world_frame
        moved = pin.SE3(T.rotation, T.translation + np.array([dx, 0.0, 0.0]))
        return set_frame_world_pose(frame, moved)(runner)

    return action


@pytest.mark.slow
def test_gizmo_drag_updates_the_draft_and_numbers_move_the_run(
        studio_root: Any, browser: Any, artifacts: Path) -> None:
    page = open_page(studio_root, browser)
    session = studio_root.session
    page.locator('[data-tree="frame:top_table"]').click()
    field = page.locator("#edit-frame-offset-xyz")
    assert numbers(field.input_value()) == [0, 0, 0]
    # a drag: several poses through the path the viser gizmo takes (the session's queue)
    for _ in range(5):
        session.submit("3D view drag", drag_step("top_table", 0.01)).result(5)
        time.sleep(0.05)
    page.wait_for_function(
        "() => document.querySelector('#edit-frame-offset-xyz').value.startsWith('0.05')")
    assert field.input_value() == "0.05, 0, 0"          # kept to 1 nm: no float noise
    page.get_by_test_id("unsaved").wait_for()
    page.screenshot(path=str(artifacts / "20-gizmo-drag-draft.png"))
    # the whole drag is one undo step
    page.get_by_role("button", name="↶ Undo").click()
    page.wait_for_function("() => !document.title.startsWith('●')")
    assert numbers(field.input_value()) == [0, 0, 0]
    page.get_by_role("button", name="↷ Redo").click()
    assert field.input_value() == "0.05, 0, 0"

    # numbers → run: the table's pose typed in the inspector moves the running table
    page.locator('[data-tree="object:Table"]').click()
    base = page.locator("#edit-object-base-xyz")
    before = session.spec.objects[0].base.xyz
    top_x = session.frame.snapshot.frame_poses["top_table"][0, 3]
    base.fill(f"{before[0] + 0.02}, {before[1]}, {before[2]}")
    base.press("Enter")
    wait_until(lambda: session.spec.objects[0].base.xyz[0] == pytest.approx(before[0] + 0.02),
               "the running table to move")
    steps = session.frame.snapshot.steps
    # the running engine's table (its frame, in the published frame) moved with it
    assert session.frame.snapshot.frame_poses["top_table"][0, 3] == \
        pytest.approx(top_x + 0.02)
    page.get_by_test_id("log-tab").click()
    page.get_by_test_id("log").get_by_text("Table: pose changed live").wait_for()
    assert session.frame.snapshot.steps >= steps                # no reset
    page.close()


@pytest.mark.slow
def test_range_cc_form(studio_root: Any, browser: Any, artifacts: Path) -> None:
    page = open_page(studio_root, browser)
    page.get_by_test_id("add-cc").click()
    dialog = page.get_by_test_id("add-cc-dialog")
    dialog.locator("#add-cc-name").fill("CC_Height")
    dialog.locator("#add-cc-vkc").select_option("VKC_TraceLine")
    dialog.locator('input[data-option="z"]').check()
    dialog.locator("#add-cc-ranges-z-min").fill("0.3")
    dialog.locator("#add-cc-ranges-z-max").fill("0.1")
    dialog.locator("#add-cc-max_error").fill("-1")
    dialog.get_by_test_id("add-submit").click()
    range_error = dialog.locator('.error[data-field="ranges.z"]')
    range_error.wait_for()
    assert "ymin 0.3 > ymax 0.1" in range_error.inner_text()
    assert "≥ 0" in dialog.locator('.error[data-field="max_error"]').inner_text()
    assert "[m]" in dialog.locator("#add-cc-ranges-z").locator("xpath=..").inner_text()
    page.screenshot(path=str(artifacts / "21-range-form.png"))
    dialog.locator("#add-cc-ranges-z-min").fill("0.04")
    dialog.locator("#add-cc-ranges-z-max").fill("")            # one-sided: z ≥ 0.04
    dialog.locator("#add-cc-max_error").fill("0.1")
    dialog.get_by_test_id("add-submit").click()
    page.locator('[data-tree="cc:CC_Height"]').wait_for()
    # the inspector shows the range back
    assert page.locator("#edit-cc-ranges-z-min").input_value() == "0.04"
    assert page.locator("#edit-cc-ranges-z-max").input_value() == ""
    page.get_by_test_id("configure").click()
    wait_until(lambda: any(c.name == "CC_Height" for c in
                           studio_root.session.spec.constraint_controllers), "configure")
    cc = next(c for c in studio_root.session.spec.constraint_controllers if c.name == "CC_Height")
    assert cc.ranges == {"z": [0.04, None]} and cc.max_error == 0.1
    page.screenshot(path=str(artifacts / "22-range-inspector.png"))
    page.close()


@pytest.mark.slow
def test_rename_keeps_the_run_and_the_save_dialog_shows_the_diff(
        studio_root: Any, browser: Any, artifacts: Path) -> None:
    page = open_page(studio_root, browser)
    page.set_default_timeout(2 * TIMEOUT_MS)   # the page is slow while the 3D view and plots run
    session = studio_root.session
    page.locator('[data-tree="cc:CC_TraceLine"]').click()     # select while idle
    name = page.locator("#edit-cc-name")
    name.wait_for()
    page.get_by_test_id("start").click()
    page.get_by_test_id("state").get_by_text("running").wait_for()
    page.wait_for_timeout(1500)
    started = session.submit(
        "clock", lambda r: r.app.ccs["CC_TraceLine"].trajectory_start_time).result(30)
    t_rename = session.frame.snapshot.time
    name.fill("CC_Line")
    name.press("Enter")
    page.locator('[data-tree="cc:CC_Line"]').wait_for()
    wait_until(lambda: "CC_Line" in session.runner.app.ccs, "the session's rename")
    assert session.runner.state.value == "running"
    assert session.submit(
        "clock", lambda r: r.app.ccs["CC_Line"].trajectory_start_time).result(30) == started
    t_after = session.frame.snapshot.time
    page.wait_for_timeout(500)
    assert session.frame.snapshot.time > t_after >= t_rename    # time goes on, no reset
    assert page.get_by_test_id("state").inner_text().lower() == "running"
    assert "= draft" in page.get_by_test_id("run-differs").inner_text()  # no Configure needed
    # the plot follows the new name and keeps the history from before the rename
    page.wait_for_function("() => window.__studio && window.__studio.plots['e-CC_Line']")
    plotted = page.evaluate("() => window.__studio.plots['e-CC_Line'].t")
    assert plotted[0] < t_rename
    page.screenshot(path=str(artifacts / "23-renamed-running.png"))

    # per-output setpoint sliders: moving the slider of z holds z there, the others at yd
    page.get_by_test_id("pause").click()
    page.get_by_test_id("state").get_by_text("paused").wait_for()
    slider = page.get_by_test_id("setpoint-slider-2")
    slider.wait_for()
    yd = list(next(t for t in session.frame.snapshot.tasks if t.name == "CC_Line").yd)
    goal = round(yd[2] + 0.1, 3)
    slider.evaluate(SET_RANGE, goal)
    wait_until(lambda: (next(c for c in session.spec.constraint_controllers
                             if c.name == "CC_Line").trajectory or {}).get("type") == "setpoint",
               "the setpoint in the session")
    value = next(c for c in session.spec.constraint_controllers
                 if c.name == "CC_Line").trajectory["value"]  # type: ignore[index]
    assert value[2] == pytest.approx(goal, abs=2e-3)
    assert [v for i, v in enumerate(value) if i != 2] == pytest.approx(
        [v for i, v in enumerate(yd) if i != 2], abs=1e-3)
    page.screenshot(path=str(artifacts / "24-setpoint-sliders.png"))

    # the save dialog shows what changes in project.yaml, as a coloured text diff
    page.locator("body").click(position={"x": 5, "y": 940})
    page.keyboard.press("Control+s")
    save = page.get_by_test_id("save-dialog")
    diff = save.get_by_test_id("save-diff")
    diff.wait_for()
    removed = save.locator(".diff-del").all_inner_texts()
    added = save.locator(".diff-add").all_inner_texts()
    assert any("CC_TraceLine" in line for line in removed), removed
    assert any("CC_Line" in line for line in added), added
    assert len(removed) == len(added) == 1, (removed, added)  # renamed in place, comments kept
    colour = save.locator(".diff-add").first.evaluate("el => getComputedStyle(el).backgroundColor")
    assert colour != "rgba(0, 0, 0, 0)"
    page.screenshot(path=str(artifacts / "25-save-diff.png"))
    save.get_by_test_id("confirm-save").click()
    save.wait_for(state="detached")
    data = yaml.safe_load((studio_root.project_dir / "project.yaml").read_text())
    assert "CC_Line" in {c["name"] for c in data["constraint_controllers"]}
    page.get_by_test_id("stop").click()
    page.close()


@pytest.mark.slow
def test_open_another_project_and_create_a_new_one(
        studio_root: Any, browser: Any, artifacts: Path) -> None:
    page = open_page(studio_root, browser)
    session = studio_root.session
    page.get_by_test_id("open-project").click()
    dialog = page.get_by_test_id("open-project-dialog")
    dialog.locator('[data-project="keep_distance"]').wait_for()
    assert "open now" in dialog.locator('[data-project="trace_line"]').inner_text()
    page.screenshot(path=str(artifacts / "26-open-dialog.png"))
    dialog.locator('[data-project="keep_distance"]').click()
    dialog.get_by_test_id("confirm-open").click()
    page.get_by_test_id("project-name").get_by_text("keep_distance").wait_for()
    page.locator('[data-tree="object:Ball"]').wait_for()
    assert session.spec.name == "keep_distance"
    # the 3D view follows the new session
    wait_until(lambda: studio_root.mirror.structure == structure_key(session.spec),
               "the 3D view to show keep_distance")
    page.wait_for_timeout(1000)
    page.screenshot(path=str(artifacts / "27-opened-keep-distance.png"))

    # an object's parameters and motion have their forms; an edit keeps what the form omits
    page.locator('[data-tree="object:Ball"]').click()
    assert page.locator("#edit-object-parameters-radius").input_value() == "0.05"
    assert page.locator("#edit-object-motion-type").input_value() == "circle"
    radius = page.locator("#edit-object-motion-radius")
    assert radius.input_value() == "0.1"
    radius.fill("0")
    radius.press("Enter")
    assert "> 0" in page.locator('.error[data-field="motion.radius"]').inner_text()
    radius.fill("0.12")
    radius.press("Enter")
    page.get_by_test_id("unsaved").wait_for()
    page.screenshot(path=str(artifacts / "27b-object-motion-form.png"))
    page.locator("body").click(position={"x": 5, "y": 940})
    page.keyboard.press("Control+s")
    save = page.get_by_test_id("save-dialog")
    save.get_by_test_id("save-diff").wait_for()
    assert save.locator(".diff-del").all_inner_texts() == ["-      radius: 0.1"]
    assert save.locator(".diff-add").all_inner_texts() == ["+      radius: 0.12"]
    save.get_by_role("button", name="Cancel").click()

    # an unsaved edit, then New…: the warning must be acknowledged first
    page.locator('[data-tree="frame:tool"]').click()
    offset = page.locator("#edit-frame-offset-xyz")
    offset.fill("0, 0, 0.01")
    offset.press("Enter")
    page.wait_for_function("() => document.title.startsWith('●')")
    page.get_by_test_id("new-project").click()
    dialog = page.get_by_test_id("new-project-dialog")
    dialog.locator("#new-project-name").fill("bad name")
    dialog.get_by_test_id("discard-warning").wait_for()
    assert dialog.get_by_test_id("confirm-new").is_disabled()
    dialog.get_by_test_id("discard-draft").check()
    dialog.get_by_test_id("confirm-new").click()
    assert "letters, digits" in dialog.locator('.error[data-field="name"]').inner_text()
    dialog.locator("#new-project-name").fill("my_cell")
    dialog.locator("#new-project-template").select_option("empty")
    page.screenshot(path=str(artifacts / "28-new-dialog.png"))
    dialog.get_by_test_id("confirm-new").click()
    page.get_by_test_id("project-name").get_by_text("my_cell").wait_for()
    page.locator('[data-tree="robot:Robot"]').wait_for()
    assert page.get_by_test_id("unsaved").count() == 0
    folder = studio_root.project_dir.parent / "my_cell"
    assert yaml.safe_load((folder / "project.yaml").read_text())["name"] == "my_cell"
    assert session.spec.name == "my_cell" and session.project_dir == folder.resolve()
    # the run works in the new project
    page.get_by_test_id("step").click()
    wait_until(lambda: session.frame.snapshot.steps >= 10, "steps in the new project")
    page.wait_for_timeout(1000)
    page.screenshot(path=str(artifacts / "29-new-project.png"))
    page.close()
