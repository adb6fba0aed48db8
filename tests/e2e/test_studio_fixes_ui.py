"""Issue 20's fixes on trace_line in a real browser: a rename to a name in use is refused at
the field (the draft keeps one element per name, Undo leaves no ghost rows); the plots put
metres and radians on their own axes, show angles unwrapped and draw no line across a gap in
the data; Teach's messages name no API route and its step exports as CSV. One server for the
module (``studio``: a copy of trace_line); the tests run in order."""

from __future__ import annotations

import itertools
import math
import time
from pathlib import Path
from typing import Any

import pytest

TIMEOUT_MS = 90_000  # the machine is shared: generous, these are not speed checks


def wait_until(predicate: Any, what: str, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.1)


def open_page(studio: Any, browser: Any, **options: Any) -> Any:
    page = browser.new_page(viewport={"width": 1500, "height": 950}, **options)
    page.set_default_timeout(TIMEOUT_MS)
    # the 3D view is not what these tests look at; under software WebGL viser's client would
    # slow every step (it runs in the page's thread): a placeholder instead
    page.route("**/viewer/", lambda route: route.fulfill(
        body="<p>(the 3D view is not drawn in this test)</p>", content_type="text/html"))
    return page


def plot(page: Any, plot_id: str) -> dict[str, Any]:
    return page.evaluate(f"() => (window.__studio && window.__studio.plots['{plot_id}']) || null") \
        or {"t": [], "cols": {}, "units": {}}


@pytest.mark.slow
def test_rename_to_a_name_in_use_is_refused_and_undo_leaves_no_ghost(
    studio: Any, browser: Any, artifacts: Path
) -> None:
    page = open_page(studio, browser)
    page.goto(studio.url + "/")
    page.locator('[data-tree="frame:endEffector_robot"]').click()
    name = page.locator("#edit-frame-name")
    name.fill("top_table")  # the table's frame has it
    message = page.locator('.error[data-field="name"]')
    message.get_by_text("taken by another object frame", exact=False).wait_for()
    name.press("Enter")
    page.screenshot(path=str(artifacts / "fixes-01-rename-refused.png"))
    assert page.locator('[data-tree="frame:top_table"]').count() == 1
    assert page.locator('[data-tree="frame:endEffector_robot"]').count() == 1
    vkc = page.locator('[data-tree="vkc:VKC_TraceLine"]')
    assert "endEffector_robot → top_table" in vkc.inner_text()
    assert page.get_by_test_id("unsaved").count() == 0  # nothing changed in the draft
    assert page.get_by_test_id("banner").count() == 0
    # a free name is taken, and Undo gives back exactly the rows of the draft
    name.fill("tool")
    name.press("Enter")
    page.locator('[data-tree="frame:tool"]').wait_for()
    assert "tool → top_table" in page.locator('[data-tree="vkc:VKC_TraceLine"]').inner_text()
    page.get_by_role("button", name="↶ Undo").click()
    page.locator('[data-tree="frame:endEffector_robot"]').wait_for()
    rows = page.locator('[data-tree^="frame:"]').evaluate_all("els => els.map(e => e.dataset.tree)")
    assert rows == ["frame:endEffector_robot", "frame:top_table"], rows
    page.close()


@pytest.mark.slow
def test_plots_one_axis_per_unit_unwrapped_angles_and_gaps(
    studio: Any, browser: Any, artifacts: Path
) -> None:
    page = open_page(studio, browser)
    dropping = [False]

    def relay(ws: Any) -> None:  # the live stream through the test: frames can be held back
        server = ws.connect_to_server()
        server.on_message(lambda message: None if dropping[0] else ws.send(message))
        ws.on_message(lambda message: server.send(message))

    page.route_web_socket("**/api/live**", relay)
    page.goto(studio.url + "/")
    page.locator('[data-tree="cc:CC_TraceLine"]').wait_for()
    page.get_by_test_id("start").click()
    page.get_by_test_id("state").get_by_text("running").wait_for()
    wait_until(lambda: len(plot(page, "y-CC_TraceLine")["t"]) > 60, "two seconds of y")

    # metres on one axis, radians on another
    y = plot(page, "y-CC_TraceLine")
    assert y["units"]["y x"] == "m" and y["units"]["y rx"] == "rad"
    assert y["units"]["yd y"] == "m" and y["units"]["yd rz"] == "rad"
    axes = page.locator('[data-plot="y-CC_TraceLine"] .u-axis').count()
    assert axes == 3, axes  # time, metres, radians
    # rx ≈ π: shown continuous and beside its yd (no −π against +π)
    rx = [v for v in y["cols"]["y rx"] if v is not None]
    rxd = [v for v in y["cols"]["yd rx"] if v is not None]
    assert all(abs(b - a) < 1.0 for a, b in itertools.pairwise(rx)), rx
    pairs = [(a, b) for a, b in zip(y["cols"]["y rx"], y["cols"]["yd rx"], strict=True)
             if a is not None and b is not None]
    assert pairs and all(abs(a - b) < 0.5 for a, b in pairs), pairs[:10]
    assert all(abs(abs(v) - math.pi) < 0.5 for v in rxd)
    page.screenshot(path=str(artifacts / "fixes-02-plots-units.png"))

    # frames held back for a while: a gap in the data, where the plots break their lines
    before = plot(page, "e-CC_TraceLine")["t"][-1]
    dropping[0] = True
    start = studio.session.frame.snapshot.time
    while studio.session.frame.snapshot.time < start + 1.0:  # Playwright's calls let the
        page.wait_for_timeout(50)                             # relay see (and drop) frames
    dropping[0] = False
    wait_until(lambda: plot(page, "e-CC_TraceLine")["t"][-1] > start + 1.5, "frames again")
    e = plot(page, "e-CC_TraceLine")
    assert "‖e‖" not in e["cols"]  # metres and radians are not added up
    t, norm = e["t"], e["cols"]["‖e‖ [m]"]
    gaps = [i for i, v in enumerate(norm) if v is None and 0 < i < len(t) - 1
            and t[i - 1] >= before - 1e-9 and t[i + 1] - t[i - 1] > 0.9]
    assert gaps, list(zip(t, norm, strict=True))[-40:]
    page.wait_for_timeout(500)
    page.screenshot(path=str(artifacts / "fixes-03-plots-gap.png"))
    page.get_by_test_id("pause").click()
    page.get_by_test_id("state").get_by_text("paused").wait_for()
    page.close()


@pytest.mark.slow
def test_teach_names_no_route_and_exports_its_step_as_csv(
    studio: Any, browser: Any, artifacts: Path, tmp_path: Path
) -> None:
    page = open_page(studio, browser, accept_downloads=True)
    page.goto(studio.url + "/#teach")
    page.get_by_test_id("teach").wait_for()
    page.get_by_test_id("start").click()  # running: the tick cannot be inspected, said plainly
    page.get_by_test_id("state").get_by_text("running").wait_for()
    page.get_by_test_id("teach-running").wait_for()
    assert "/api/" not in page.get_by_test_id("teach").inner_text()
    assert "/api/" not in (page.get_by_test_id("teach-step").get_attribute("title") or "")
    page.get_by_test_id("teach-pause").click()
    page.get_by_test_id("state").get_by_text("paused").wait_for()
    page.get_by_test_id("teach-step").click()
    page.get_by_test_id("teach-cc").wait_for()
    with page.expect_download() as download_info:
        page.get_by_test_id("teach-csv").click()
    download = download_info.value
    assert download.suggested_filename.endswith("-CC_TraceLine.csv")
    target = tmp_path / download.suggested_filename
    download.save_as(str(target))
    text = target.read_text()
    blocks = text.strip().split("\n\n")
    assert any(b.startswith("CC CC_TraceLine\noutput,kind,unit,y,yd") for b in blocks), text[:400]
    cc = next(b for b in blocks if b.startswith("CC CC_TraceLine")).splitlines()
    assert [r.split(",")[0] for r in cc[2:]] == ["x", "y", "z", "rx", "ry", "rz"]
    assert any(b.startswith("A: the rows of CC_TraceLine on level 1") for b in blocks)
    shown = page.get_by_test_id("teach-cc").inner_text()
    assert cc[2].split(",")[2] == "m" and "x" in shown
    page.screenshot(path=str(artifacts / "fixes-04-teach-csv.png"))
    page.close()
