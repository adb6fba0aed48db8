"""Teaching mode in a real browser: step three ticks, check the shown matrices against the
API's values (and the API against the engine), open the glossary from a term, follow the
trace_line tutorial's first steps."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest

from studio.introspection import inspect_tick
from studio.project.io import build_application, load_project

TIMEOUT_MS = 120_000  # generous: software WebGL of the 3D view on a loaded machine


def shown(page: Any, table: str, row: int, col: int | str) -> float:
    """The number shown in cell (row, col) of teaching table ``table``."""
    text = page.locator(f'[data-testid="{table}"] td[data-cell="{row},{col}"]').inner_text()
    text = text.strip().replace("−", "-")
    return 0.0 if text == "≈0" else float(text)  # ≈0: below 1e-12


def close_enough(value: float, expected: float) -> bool:
    """Within the display's rounding: 4 decimals, or 4 significant digits."""
    return abs(value - expected) <= max(6e-5, 6e-4 * abs(expected), 1e-12)


def api_tick(page: Any, url: str) -> dict[str, Any]:
    response = page.request.get(url + "/api/teaching/tick?task=CC_TraceLine")
    assert response.ok, response.text()
    body: dict[str, Any] = response.json()
    return body


@pytest.mark.slow
def test_step_three_ticks_glossary_and_tutorial(studio: Any, browser: Any, artifacts: Path) -> None:
    page = browser.new_page(viewport={"width": 1600, "height": 1000})
    page.set_default_timeout(TIMEOUT_MS)
    page.goto(studio.url + "/")
    page.get_by_test_id("project-name").get_by_text("trace_line").wait_for()
    page.get_by_test_id("workspace-teach").click()
    page.get_by_test_id("teach").wait_for()

    # step three ticks, one at a time
    for tick in (1, 2, 3):
        page.get_by_test_id("teach-step").click()
        page.get_by_test_id("teach-info").get_by_text(f"tick {tick} ").wait_for()
    page.get_by_test_id("teach-a").wait_for()
    page.wait_for_timeout(300)
    page.screenshot(path=str(artifacts / "teach-01-three-ticks.png"), full_page=True)

    body = api_tick(page, studio.url)
    assert body["tick"] == 2 and body["steps"] == 3 and body["state"] == "paused"
    task = body["task"]
    # the shown χf, y, A rows and contributions are the API's
    for i, value in enumerate(task["chi_f"]):
        assert close_enough(shown(page, "teach-chi", i, 0), value), ("χf", i)
    for i, value in enumerate(task["y"]):
        assert close_enough(shown(page, "teach-cc", i, 0), value), ("y", i)
        assert close_enough(shown(page, "teach-cc", i, 4), task["ydot_desired"][i]), ("ẏ°d", i)
    for r, row in enumerate(task["A"]):
        for c, value in enumerate(row):
            assert close_enough(shown(page, "teach-a", r, c), value), ("A", r, c)
    for r, row in enumerate(task["Jf"]):
        for c, value in enumerate(row):
            assert close_enough(shown(page, "teach-jf", r, c), value), ("Jf", r, c)
    for j, value in enumerate(body["levels"][0]["delta_qdot"]):
        assert close_enough(shown(page, "teach-contrib", j, 0), value), ("Δq̇", j)
        assert close_enough(shown(page, "teach-contrib", j, "tick"), body["qdot"][j])
    labels = page.locator('[data-testid="teach-a"] thead th').all_inner_texts()
    assert "q1" in labels and "q7" in labels
    assert page.locator('[data-testid="teach-chi"] th.rowlabel').all_inner_texts()[:3] == [
        "x", "y", "z"]
    residual = float(page.get_by_test_id("teach-residual").inner_text())
    assert residual == pytest.approx(task["closure"]["residual"], rel=1e-2, abs=1e-20)

    # ... and the API's are the engine's: the same project ticked three times here
    app = build_application(load_project(studio.project_dir), studio.project_dir)
    for _ in range(3):
        app.tick()
    engine = inspect_tick(app, "CC_TraceLine")
    np.testing.assert_allclose(task["chi_f"], engine.task.chi_f, atol=1e-10)
    np.testing.assert_allclose(task["A"], engine.task.A, atol=1e-9)
    np.testing.assert_allclose(body["qdot"], engine.qdot, atol=1e-9)

    # the glossary from a term
    page.locator('[data-testid="teach-a-card"] h4 .term[data-term="a"]').click()
    entry = page.get_by_test_id("glossary-a")
    entry.wait_for()
    assert "current" in (entry.get_attribute("class") or "")
    assert "A = Cq + Cf H" in entry.inner_text()
    page.screenshot(path=str(artifacts / "teach-02-glossary.png"))
    page.get_by_test_id("glossary").get_by_role("button", name="close").click()

    # the VKC chains in 3D: the toggle switches the 3D view's chains on (and off again)
    page.get_by_test_id("teach-chains").check()
    note = page.get_by_test_id("teach-chains-note")
    note.wait_for()
    assert "draws each VKC's virtual joints" in note.inner_text()
    assert page.get_by_test_id("teach-chains").is_checked()
    assert httpx.get(studio.url + "/api/studio/viewer").json()["show_vkc_chains"] is True
    page.get_by_test_id("teach-chains").uncheck()
    page.wait_for_function("() => !document.querySelector('[data-testid=teach-chains-note]')")
    assert httpx.get(studio.url + "/api/studio/viewer").json()["show_vkc_chains"] is False

    # the trace_line tutorial's first steps
    page.get_by_test_id("tutorial-start-trace_line").click()
    panel = page.get_by_test_id("tutorial")
    panel.wait_for()
    assert page.get_by_test_id("tutorial-step-title").inner_text() == (
        "Select the constraint-controller")
    assert page.get_by_test_id("tutorial-status").inner_text().startswith("waiting")
    assert page.get_by_test_id("tutorial-next").is_disabled()
    page.get_by_test_id("tutorial-go").click()  # to Scene & tasks
    page.get_by_test_id("tutorial-highlight").wait_for()
    page.screenshot(path=str(artifacts / "teach-03-tutorial-step1.png"))
    page.locator('[data-tree="cc:CC_TraceLine"]').click()
    page.get_by_test_id("tutorial-status").get_by_text("✓ done").wait_for()
    page.get_by_test_id("tutorial-next").click()
    assert page.get_by_test_id("tutorial-step-title").inner_text() == "Read what its VKC is"
    page.locator('[data-tree="vkc:VKC_TraceLine"]').click()
    page.get_by_test_id("tutorial-status").get_by_text("✓ done").wait_for()
    page.get_by_test_id("tutorial-next").click()
    assert page.get_by_test_id("tutorial-step-title").inner_text() == "Press Start"
    page.get_by_test_id("tutorial-highlight").wait_for()
    page.get_by_test_id("start").click()
    page.get_by_test_id("tutorial-status").get_by_text("✓ done").wait_for()
    page.get_by_test_id("tutorial-next").click()
    assert page.get_by_test_id("tutorial-step-title").inner_text() == (
        "Watch the error stay small")
    page.get_by_test_id("tutorial-status").get_by_text("✓ done").wait_for()
    page.screenshot(path=str(artifacts / "teach-04-tutorial-running.png"))
    # while running, the teaching API refuses and says how to get a tick
    running = page.request.get(studio.url + "/api/teaching/tick?task=CC_TraceLine")
    assert running.status == 409 and "pause" in running.json()["error"]["message"]
    page.get_by_test_id("pause").click()
    page.get_by_test_id("state").get_by_text("paused").wait_for()
    page.close()


def next_step(page: Any, title: str, timeout_ms: float = TIMEOUT_MS) -> None:
    """Wait until the tutorial's current step is done (reading steps: at once), press Next,
    expect ``title``."""
    page.locator('[data-testid="tutorial-next"]:enabled').wait_for(timeout=timeout_ms)
    page.get_by_test_id("tutorial-next").click()
    page.get_by_test_id("tutorial-step-title").get_by_text(title, exact=True).wait_for()


@pytest.mark.slow
def test_laser_tracing_tutorial_opens_its_project_and_follows_the_fsm(
        teaching_studio: Any, browser: Any, artifacts: Path) -> None:
    page = browser.new_page(viewport={"width": 1600, "height": 1000})
    page.set_default_timeout(TIMEOUT_MS)
    page.goto(teaching_studio.url + "/")
    page.get_by_test_id("project-name").get_by_text("trace_line").wait_for()
    page.get_by_test_id("workspace-teach").click()
    page.get_by_test_id("tutorial-start-laser_tracing").click()
    wrong = page.get_by_test_id("tutorial-wrong-project")
    wrong.wait_for()
    assert "laser_tracing" in wrong.inner_text() and "trace_line" in wrong.inner_text()
    page.screenshot(path=str(artifacts / "teach-05-other-project.png"))
    page.get_by_test_id("tutorial-open-project").click()  # switches and reloads the page
    page.get_by_test_id("project-name").get_by_text("laser_tracing").wait_for()
    page.get_by_test_id("tutorial-step-title").get_by_text("Select the table task").wait_for()
    assert page.get_by_test_id("tutorial-progress").inner_text() == "step 1 of 9"

    page.get_by_test_id("tutorial-go").click()
    page.locator('[data-tree="cc:CC_LaserOnTable"]').click()
    next_step(page, "The composite task")
    next_step(page, "Press Start")  # a reading step: Next at once
    page.get_by_test_id("start").click()
    next_step(page, "Watch the circle")
    next_step(page, "Send e_next", timeout_ms=240_000)
    page.screenshot(path=str(artifacts / "teach-06-laser-circle.png"))
    page.get_by_test_id("tutorial-send-e_next").click()
    next_step(page, "Both lasers trace")
    next_step(page, "e_next again: HoldStill")
    page.get_by_test_id("tutorial-send-e_next").click()
    next_step(page, "Three priority levels at work")
    assert "itasc:HoldStill" in page.get_by_test_id("fsm").inner_text()

    page.get_by_test_id("tutorial-go").click()  # to Teach
    page.get_by_test_id("teach-step").click()
    page.get_by_test_id("teach-task").select_option("CC_LaserOnTable")
    page.get_by_test_id("teach-contrib").wait_for()
    page.get_by_test_id("tutorial-status").get_by_text("✓ done").wait_for()
    page.wait_for_timeout(300)
    page.screenshot(path=str(artifacts / "teach-07-laser-levels.png"))

    response = page.request.get(teaching_studio.url + "/api/teaching/tick?task=CC_LaserOnTable")
    assert response.ok, response.text()
    body = response.json()
    assert body["state"] == "paused" and body["solver"] == "weighted_qp"
    assert [level["priority"] for level in body["levels"]] == [1, 2, 3]
    heads = page.locator('[data-testid="teach-contrib"] thead th').all_inner_texts()
    assert [h.split("\n")[0] for h in heads[1:4]] == ["level 1", "level 2", "level 3"]
    total = np.sum([level["delta_qdot"] for level in body["levels"]], axis=0)
    np.testing.assert_allclose(total, body["qdot_sum"], atol=1e-12)
    for j in range(14):
        for k in range(3):
            assert close_enough(shown(page, "teach-contrib", j, k),
                                body["levels"][k]["delta_qdot"][j]), (j, k)
    assert close_enough(shown(page, "teach-effect", 2, 1), body["effect"][2][1])
    next_step(page, "Done: a working skill")
    page.get_by_test_id("tutorial-finish").click()
    assert page.get_by_test_id("tutorial").count() == 0
    page.close()
