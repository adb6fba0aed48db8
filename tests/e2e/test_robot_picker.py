"""The robot picker in a real browser: the Add-robot dialog lists example-robot-data's
models with their DOF and a thumbnail from the server, filtered by category and name, and
picking one fills the model field; the new robot then validates and lands in the draft."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

TIMEOUT_MS = 180_000  # the first listing loads every model (seconds on a loaded machine)


@pytest.mark.slow
def test_pick_a_robot_model_with_its_thumbnail(studio: Any, browser: Any, artifacts: Path) -> None:
    page = browser.new_page(viewport={"width": 1500, "height": 950})
    page.set_default_timeout(TIMEOUT_MS)
    page.goto(studio.url + "/")
    page.locator('[data-tree="cc:CC_TraceLine"]').wait_for()
    page.get_by_title("Add a robot").click()
    dialog = page.get_by_test_id("add-robot-dialog")
    card = dialog.get_by_test_id("robot-card-xarm7")
    card.wait_for()
    assert "7 DOF" in card.inner_text()
    assert dialog.get_by_test_id("robot-card-pr2").count() == 0  # arms only at first
    dialog.get_by_test_id("robot-category").select_option("mobile_manipulator")
    assert "mobile" in dialog.get_by_test_id("robot-card-pr2").inner_text()
    dialog.get_by_test_id("robot-search").fill("xarm")
    assert dialog.locator(".robot-card").count() == 1
    page.wait_for_function(
        "() => { const i = document.querySelector('[data-testid=robot-card-xarm7] img');"
        " return i && i.complete && i.naturalWidth > 0; }", timeout=TIMEOUT_MS)
    card.click()
    assert dialog.locator("#add-robot-model").input_value() == "xarm7"
    dialog.locator("#add-robot-name").fill("Arm2")
    page.screenshot(path=str(artifacts / "robot_picker.png"))
    dialog.get_by_test_id("add-submit").click()
    dialog.wait_for(state="detached")
    page.locator('[data-tree="robot:Arm2"]').wait_for()
