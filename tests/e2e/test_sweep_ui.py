"""The Sweep workspace in a real browser: pick CC_TraceLine.kp from the schema (units,
bounds), a bad value refused at once, a 4-run sweep on Ray while the session runs, the
chart and the sortable table fill, the best run loaded into the draft, then saved."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import pytest
import yaml

pytest.importorskip("ray")

TIMEOUT_MS = 60_000
SWEEP_TIMEOUT_MS = 300_000  # Ray's start on a busy machine, then four short runs


@pytest.mark.slow
def test_a_four_run_sweep_loads_the_best_run_into_the_draft(
    studio: Any, browser: Any, artifacts: Path
) -> None:
    page = browser.new_page(viewport={"width": 1500, "height": 950})
    page.set_default_timeout(TIMEOUT_MS)
    try:
        page.goto(studio.url + "/#sweep")
        page.get_by_test_id("workspace-sweep-view").wait_for()
        page.get_by_test_id("start").click()  # the live session runs beside the sweep
        page.get_by_test_id("sweep-add-param").click()
        page.get_by_test_id("sweep-name-0").select_option("CC_TraceLine.kp")
        meta = page.get_by_test_id("sweep-meta-0")
        meta.get_by_text("now 10 [1/s], ≥ 0").wait_for()
        page.get_by_test_id("sweep-mode-0").select_option("list")
        page.get_by_test_id("sweep-list-0").fill("1,-3")
        page.get_by_test_id("sweep-start").click()
        page.get_by_test_id("sweep-problem").get_by_text("below the minimum 0").wait_for()
        page.get_by_test_id("sweep-list-0").fill("1,3,10,30")
        page.get_by_test_id("sweep-duration").fill("1")
        page.get_by_test_id("sweep-planned").get_by_text("4 runs").wait_for()
        page.get_by_test_id("sweep-start").click()
        progress = page.get_by_test_id("sweep-progress")
        progress.wait_for()
        page.screenshot(path=str(artifacts / "sweep-01-started.png"))
        page.locator('[data-testid="sweep-progress"][data-state="done"]').wait_for(
            timeout=SWEEP_TIMEOUT_MS)
        table = page.get_by_test_id("sweep-table")
        assert table.locator("tbody tr").count() == 4
        plot = page.get_by_test_id("sweep-plot-CC_TraceLine.kp")
        assert plot.get_attribute("data-points") == "4"
        # sorted by objective (ascending) first: the best run is on top; the best is kp = 30
        # (the largest gain tracks the moving line most closely)
        first = table.locator("tbody tr").first
        assert "best" in (first.get_attribute("class") or "")
        assert first.locator("td").nth(1).inner_text() == "30"
        page.get_by_test_id("sweep-sort-CC_TraceLine.kp").click()  # sort by kp
        assert table.locator("tbody tr").first.locator("td").nth(1).inner_text() == "1"
        page.screenshot(path=str(artifacts / "sweep-02-done.png"))
        assert page.get_by_test_id("unsaved").count() == 0
        page.get_by_test_id("sweep-load-best").click()
        page.get_by_test_id("sweep-notice").get_by_text(
            re.compile(r"run 3 loaded into the draft: CC_TraceLine.kp = 30")).wait_for()
        page.get_by_test_id("unsaved").wait_for()
        # a click on a row loads that run instead
        table.locator("tbody tr").nth(1).click()  # kp = 3 (sorted by kp)
        page.get_by_test_id("sweep-notice").get_by_text("CC_TraceLine.kp = 3 ").wait_for()
        page.get_by_test_id("sweep-load-best").click()
        page.get_by_test_id("save").click()
        save = page.get_by_test_id("save-dialog")
        save.wait_for()
        save.get_by_test_id("confirm-save").click()
        save.wait_for(state="detached")
        saved = yaml.safe_load((studio.project_dir / "project.yaml").read_text())
        assert saved["constraint_controllers"][0]["kp"] == 30
        assert studio.session.frame.state.value == "running"
        page.screenshot(path=str(artifacts / "sweep-03-loaded.png"))
    finally:
        page.close()
        service = getattr(studio.server.server.config.app.state, "sweeps", None)
        if service is not None:
            service.close()
