"""The studio in a real browser: open trace_line, add an object frame and a CC with the UI
only, start, watch the error fall, tune Kp with the slider, save, reload, validation."""

from __future__ import annotations

import math
import re
import time
from pathlib import Path
from typing import Any

import pytest
import yaml

TIMEOUT_MS = 30_000

SET_RANGE = """(el, v) => {
  const setter = Object.getOwnPropertyDescriptor(HTMLInputElement.prototype, 'value').set;
  setter.call(el, String(v));
  el.dispatchEvent(new Event('input', {bubbles: true}));
}"""


def error_series(page: Any, task: str) -> tuple[list[float], list[float]]:
    """The plotted error norm of ``task``: times and values, read from the page."""
    data = page.evaluate(f"() => window.__studio && window.__studio.plots['e-{task}']")
    if not data:
        return [], []
    pairs = [(t, e) for t, e in zip(data["t"], data["cols"]["‖e‖"], strict=False)
             if e is not None]
    return [p[0] for p in pairs], [p[1] for p in pairs]


def wait_for_series(page: Any, task: str, predicate: Any, timeout_s: float = 40.0) -> tuple[
        list[float], list[float]]:
    deadline = time.monotonic() + timeout_s
    while True:
        t, e = error_series(page, task)
        if t and predicate(t, e):
            return t, e
        if time.monotonic() > deadline:
            last = list(zip(t, e, strict=True))[-5:]
            raise AssertionError(f"the plot of {task} did not get there: {last}")
        page.wait_for_timeout(200)


def decay_rate(t: list[float], e: list[float], t0: float, t1: float) -> float:
    """-d ln|e| / dt between the first samples at or after t0 and t1."""
    i0 = next(i for i, x in enumerate(t) if x >= t0)
    i1 = next(i for i, x in enumerate(t) if x >= t1)
    return -(math.log(e[i1]) - math.log(e[i0])) / (t[i1] - t[i0])


@pytest.mark.slow
def test_design_run_tune_save(studio: Any, browser: Any, artifacts: Path) -> None:
    page = browser.new_page(viewport={"width": 1500, "height": 950})
    page.set_default_timeout(TIMEOUT_MS)
    page.goto(studio.url + "/")
    page.get_by_test_id("project-name").get_by_text("trace_line").wait_for()
    page.locator('[data-tree="cc:CC_TraceLine"]').wait_for()
    page.wait_for_timeout(1000)  # the 3D view draws (software WebGL)
    page.screenshot(path=str(artifacts / "01-open.png"))

    # an object frame, with the UI only
    page.get_by_test_id("add-frame").click()
    dialog = page.get_by_test_id("add-frame-dialog")
    dialog.locator("#add-frame-name").fill("mount")
    dialog.locator("#add-frame-body").select_option("Robot")
    dialog.locator("#add-frame-segment").click()            # a searchable list of the links
    dialog.locator('#add-frame-segment-list [data-option="panda_link8"]').click()
    dialog.locator("#add-frame-offset-xyz").fill("0, 0, 0.1")
    page.screenshot(path=str(artifacts / "02-add-frame.png"))
    dialog.get_by_test_id("add-submit").click()
    page.locator('[data-tree="frame:mount"]').wait_for()
    assert page.get_by_test_id("unsaved").is_visible()

    # a CC on a joint; first with bad values: the messages appear next to the fields
    page.get_by_test_id("add-cc").click()
    dialog = page.get_by_test_id("add-cc-dialog")
    dialog.locator("#add-cc-name").fill("CC_Joint")
    dialog.locator("#add-cc-kp").fill("-1")
    dialog.locator("#add-cc-priority").fill("0")
    dialog.get_by_test_id("add-submit").click()
    kp_error = dialog.locator('.error[data-field="kp"]')
    kp_error.wait_for()
    assert "≥ 0" in kp_error.inner_text()
    assert "≥ 1" in dialog.locator('.error[data-field="priority"]').inner_text()
    assert dialog.locator('.error[data-field="outputs"]').is_visible()
    page.screenshot(path=str(artifacts / "03-validation.png"))

    dialog.locator("#add-cc-kp").fill("0.5")
    dialog.locator("#add-cc-priority").fill("2")
    dialog.locator('input[data-option="Robot.panda_joint3"]').check()
    dialog.locator("#add-cc-trajectory-type").select_option("setpoint")
    dialog.locator("#add-cc-trajectory-value").fill("0.3, 0.1")  # one too many: the server says so
    dialog.get_by_test_id("add-submit").click()
    dialog.locator('.error[data-field="trajectory.value"], .error.block').first.wait_for()
    dialog.locator("#add-cc-trajectory-value").fill("0.3")
    dialog.get_by_test_id("add-submit").click()
    page.locator('[data-tree="cc:CC_Joint"]').wait_for()
    assert "differs" in page.get_by_test_id("run-differs").inner_text()

    # start: the draft is configured into the session, the error of CC_Joint falls
    page.get_by_test_id("start").click()
    page.get_by_test_id("state").get_by_text("running").wait_for()
    page.get_by_test_id("plot-task").select_option("CC_Joint")
    t, e = wait_for_series(page, "CC_Joint", lambda t, e: t[-1] - t[0] > 2.5)
    start = max(e[:10])
    assert start > 0.4, e[:10]                     # q3 starts at -0.254, the setpoint is 0.3
    assert e[-1] < 0.6 * start, (start, e[-1])
    slow = decay_rate(t, e, t[0] + 0.5, t[-1])
    # pause while tuning, so that the comparison does not depend on how fast the page is
    page.get_by_test_id("pause").click()
    page.get_by_test_id("state").get_by_text("paused").wait_for()
    page.locator('[data-tree="cc:CC_Joint"]').click()
    page.get_by_test_id("live-tuning").wait_for()
    page.screenshot(path=str(artifacts / "04-running.png"))

    # Kp with the slider: the error now falls much faster
    page.get_by_test_id("kp-slider").evaluate(SET_RANGE, 5)
    page.get_by_test_id("live-kp").get_by_text("5", exact=True).wait_for()
    t_change = studio.session.frame.snapshot.time   # paused: Kp = 5 from here on
    page.get_by_test_id("start").click()
    page.get_by_test_id("state").get_by_text("running").wait_for()
    t, e = wait_for_series(page, "CC_Joint", lambda t, e: t[-1] > t_change + 0.6)
    after = [(x, y) for x, y in zip(t, e, strict=True) if t_change <= x <= t_change + 0.6
             and y > 1e-9]                              # above the numerical floor
    assert len(after) >= 2, list(zip(t, e, strict=True))[-10:]
    fast = -(math.log(after[-1][1]) - math.log(after[0][1])) / (after[-1][0] - after[0][0])
    assert fast > 3 * slow, (slow, fast)
    page.screenshot(path=str(artifacts / "05-tuned.png"))

    # save (Ctrl+S shows what changes in the file), then save the tuned Kp as the default
    page.locator("body").click(position={"x": 5, "y": 940})
    page.keyboard.press("Control+s")
    save = page.get_by_test_id("save-dialog")
    save.wait_for()
    diff = save.get_by_test_id("save-diff")       # the text diff of project.yaml
    diff.wait_for()
    added = "\n".join(diff.locator(".diff-add").all_inner_texts())
    assert "mount" in added and "CC_Joint" in added
    page.screenshot(path=str(artifacts / "06-save.png"))
    save.get_by_test_id("confirm-save").click()
    save.wait_for(state="detached")
    page.locator('[data-tree="cc:CC_Joint"]').click()
    page.get_by_test_id("save-default").click()
    page.wait_for_function("() => !document.title.startsWith('●')")
    data = yaml.safe_load((studio.project_dir / "project.yaml").read_text())
    assert any(f["name"] == "mount" and f["segment"] == "panda_link8"
               for f in data["object_frames"])
    cc = next(c for c in data["constraint_controllers"] if c["name"] == "CC_Joint")
    assert cc["kp"] == pytest.approx(5.0) and cc["outputs"] == ["Robot.panda_joint3"]

    # reload: the edits come back from the file
    page.reload()
    page.locator('[data-tree="cc:CC_Joint"]').wait_for()
    page.locator('[data-tree="frame:mount"]').wait_for()
    assert page.get_by_test_id("unsaved").count() == 0
    page.locator('[data-tree="cc:CC_Joint"]').click()
    assert re.search(r"\b5\b", page.get_by_test_id("live-kp").inner_text())
    page.wait_for_timeout(500)
    page.screenshot(path=str(artifacts / "07-reloaded.png"))
    page.get_by_test_id("stop").click()
    page.close()


def test_frame_offset_live_undo_redo_and_log(studio: Any, browser: Any, artifacts: Path) -> None:
    """A frame's offset typed in the inspector moves the running frame at once (no rebuild);
    undo and redo walk the draft; the log tells what happened."""
    page = browser.new_page(viewport={"width": 1500, "height": 950})
    page.set_default_timeout(TIMEOUT_MS)
    page.goto(studio.url + "/")
    page.locator('[data-tree="frame:top_table"]').click()
    field = page.locator("#edit-frame-offset-xyz")
    field.fill("0.05, 0, 0")
    field.press("Enter")
    page.get_by_test_id("unsaved").wait_for()
    page.get_by_text("0.05, 0, 0", exact=True).wait_for()          # the session's offset followed
    steps_before = studio.session.frame.snapshot.steps
    assert studio.session.spec.object_frames[1].offset.xyz == [0.05, 0.0, 0.0]
    page.screenshot(path=str(artifacts / "08-frame-inspector.png"))

    page.get_by_role("button", name="↶ Undo").click()
    page.wait_for_function("() => !document.title.startsWith('●')")
    assert field.input_value() == "0, 0, 0"
    page.get_by_role("button", name="↷ Redo").click()
    page.get_by_test_id("unsaved").wait_for()
    assert field.input_value() == "0.05, 0, 0"
    assert studio.session.frame.snapshot.steps >= steps_before   # the run was not reset

    page.get_by_test_id("log-tab").click()
    log = page.get_by_test_id("log")
    assert "offset changed live" in log.inner_text()
    page.screenshot(path=str(artifacts / "09-log.png"))
    page.close()
