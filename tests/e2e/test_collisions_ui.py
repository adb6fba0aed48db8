"""The Collisions workspace in a real browser: pick a robot link and an object, add the
pair (it appears in the draft's table), remove it again."""

from __future__ import annotations

from pathlib import Path
from typing import Any

TIMEOUT_MS = 60_000  # generous: the machine may be busy


def test_add_and_remove_a_collision_pair(studio: Any, browser: Any, artifacts: Path) -> None:
    page = browser.new_page(viewport={"width": 1500, "height": 950})
    page.set_default_timeout(TIMEOUT_MS)
    page.goto(studio.url + "/#collisions")
    page.get_by_test_id("collisions").wait_for()
    page.get_by_test_id("pair-body1").select_option("Robot")
    # the links with collision geometry come from GET /api/collisions
    page.locator('[data-testid="pair-link1"] option[value="panda_hand"]').wait_for(state="attached")
    page.get_by_test_id("pair-link1").select_option("panda_hand")
    page.get_by_test_id("pair-body2").select_option("Table")
    page.get_by_test_id("pair-name").fill("hand_table")
    page.get_by_test_id("pair-d_s").fill("0.02")
    page.get_by_test_id("pair-add").click()
    row = page.get_by_test_id("pair-row-hand_table")
    row.wait_for()
    text = row.inner_text()
    assert "Robot/panda_hand" in text and "Table" in text and "0.02" in text
    page.screenshot(path=str(artifacts / "collisions-01-pair-added.png"))
    # a second pair with the same name is refused
    page.get_by_test_id("pair-name").fill("hand_table")
    page.get_by_test_id("pair-add").click()
    page.get_by_test_id("pair-problem").get_by_text("exists already").wait_for()
    page.get_by_test_id("pair-remove-hand_table").click()
    row.wait_for(state="detached")
    page.close()
