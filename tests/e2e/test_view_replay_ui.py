"""The 3D view and replay in a real browser: the page's input latency with the 3D view on
(figures printed), the view's camera bar and readability (screenshots), the replay
timeline scrubbed to t = 5 s of a laser_tracing run, and the 3D view beside a workspace
(a layout remembered across reloads)."""

from __future__ import annotations

import shutil
import statistics
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import LASER_TRACING, Studio, _require

from backend.state import LiveFrame

TIMEOUT_MS = 60_000
#: a generous sanity bound [ms] on the median click-to-update latency (not a speed claim)
LATENCY_SANITY_MS = 5000.0

CLICK_LATENCY = """(selector) => {
  const el = document.querySelector(selector);
  window.__clickLatency = new Promise((resolve) => {
    let t0 = null;
    const observer = new MutationObserver(() => {
      if (t0 !== null && el.classList.contains('selected')) {
        observer.disconnect();
        resolve(performance.now() - t0);
      }
    });
    observer.observe(el, { attributes: true, attributeFilter: ['class'] });
    el.addEventListener('pointerdown', (e) => { t0 = e.timeStamp; }, { once: true });
    setTimeout(() => { observer.disconnect(); resolve(-1); }, 60000);
  });
}"""


def _open(studio: Studio, browser: Any, query: str = "") -> Any:
    page = browser.new_page(viewport={"width": 1500, "height": 950})
    page.set_default_timeout(TIMEOUT_MS)
    page.goto(studio.url + "/" + query)
    page.get_by_test_id("scene-tree").wait_for()
    page.frame_locator('[data-testid="viewer"]').locator("canvas").first.wait_for(state="attached")
    return page


def _click_latencies(page: Any, items: list[str], rounds: int) -> list[float]:
    """Click tree items in turn; per click, ms from the pointer press (its event time) to
    the item showing as selected (a DOM mutation): the wait of the input on the page's
    main thread, React's update and the layout."""
    figures = []
    for i in range(rounds):
        selector = f'[data-tree="{items[i % len(items)]}"]'
        page.evaluate(CLICK_LATENCY, selector)
        page.locator(selector).click()
        value = page.evaluate("() => window.__clickLatency")
        assert value >= 0, f"{selector} was never shown selected"
        figures.append(float(value))
    return figures


def _latency_with_the_3d_view_on(studio: Studio, browser: Any, modes: tuple[tuple[str, str], ...]
                                 ) -> dict[str, list[float]]:
    """Clicks in "Scene & tasks" with the 3D view shown and the robot moving: the UI reacts
    (each click selects its item); the latency is printed for the view isolated in its
    own process (the default on loopback) and budgeted on the page's thread."""
    items = ["frame:endEffector_robot", "frame:top_table", "cc:CC_TraceLine", "object:Table"]
    studio.session.submit("start", lambda r: r.start()).result(30)  # the view moves
    results = {}
    try:
        # (?view=unlimited is left out: on a loaded 2-core machine a click there was not
        # taken within Playwright's 60 s)
        for label, query in modes:
            page = _open(studio, browser, query)
            mode = page.get_by_test_id("viewer").get_attribute("data-mode")
            assert mode == (label.split()[0])
            page.wait_for_timeout(1500)
            results[label] = _click_latencies(page, items, 6)
            print(f"\n{label}: {[round(x) for x in results[label]]} ms", flush=True)
            if mode == "limited":
                counts = page.evaluate("() => window.itascViewLimiter.counts()")
                assert counts["ran"] > 0, "the 3D view never rendered"
                # another workspace: the view is hidden, its frames stop
                page.get_by_test_id("workspace-skills").click()
                page.wait_for_timeout(1000)
                before = page.evaluate("() => window.itascViewLimiter.counts().ran")
                page.wait_for_timeout(2000)
                assert page.evaluate("() => window.itascViewLimiter.counts().ran") == before
                page.get_by_test_id("workspace-design").click()
                deadline = time.monotonic() + 30
                while page.evaluate("() => window.itascViewLimiter.counts().ran") <= before:
                    assert time.monotonic() < deadline, "the view did not resume"
                    page.wait_for_timeout(200)
            page.close()
    finally:
        studio.session.submit("pause", lambda r: r.pause()).result(30)
    import os

    load = os.getloadavg()[0]
    for label, figures in results.items():
        print(f"\nclick -> selected with the 3D view on, {label}: median "
              f"{statistics.median(figures):.0f} ms, max {max(figures):.0f} ms, "
              f"n = {len(figures)} (load {load:.1f})")
    return results


@pytest.mark.slow
def test_input_latency_with_the_3d_view_on(studio: Studio, browser: Any, artifacts: Path) -> None:
    """The default view (isolated in its own renderer process): clicks are taken at once."""
    results = _latency_with_the_3d_view_on(studio, browser, (("isolated (default)", ""),))
    assert statistics.median(results["isolated (default)"]) < LATENCY_SANITY_MS


@pytest.mark.slow
def test_input_latency_with_the_3d_view_limited(studio: Studio, browser: Any,
                                                artifacts: Path) -> None:
    """The limited mode (frames budgeted on the page's thread): the UI still reacts, and the
    view's frames stop while it is hidden and resume when it is shown again."""
    results = _latency_with_the_3d_view_on(studio, browser, (("limited", "?view=limited"),))
    assert statistics.median(results["limited"]) < LATENCY_SANITY_MS


@pytest.mark.slow
def test_the_camera_bar_frames_the_scene_and_the_selection(
        studio: Studio, browser: Any, artifacts: Path) -> None:
    studio.session.submit("step", lambda r: r.step(400)).result(30)
    page = _open(studio, browser)
    mirror = studio.mirror
    page.wait_for_timeout(2500)
    # viser's software-WebGL toast (a software renderer here) is not shown in the studio
    viewer = page.frame_locator('[data-testid="viewer"]')
    assert viewer.get_by_text("Software WebGL rendering detected").count() == 0
    page.screenshot(path=str(artifacts / "41-view-on-open.png"))
    page.get_by_test_id("camera-top").click()
    page.wait_for_timeout(1500)
    assert mirror.last_camera is not None
    position, look_at = mirror.last_camera
    assert position[2] > look_at[2] + 0.5
    page.screenshot(path=str(artifacts / "42-view-top.png"))
    # selecting a frame frames it and shows its gizmo only
    page.locator('[data-tree="frame:top_table"]').click()
    top = studio.session.frame.snapshot.frame_poses["top_table"][:3, 3]

    def on_top() -> bool:
        return mirror.last_camera is not None and bool(
            np.allclose(mirror.last_camera[1], top, atol=1e-6))

    deadline = time.monotonic() + 20
    while not on_top():
        assert time.monotonic() < deadline, "the camera did not frame the selected frame"
        page.wait_for_timeout(100)
    gizmos = {n: h for n, h in mirror.handles.items() if n.startswith("/gizmos/")}
    deadline = time.monotonic() + 20
    while [n for n, h in gizmos.items() if h.visible] != ["/gizmos/frames/top_table"]:
        assert time.monotonic() < deadline, "only the selected frame's gizmo should show"
        page.wait_for_timeout(100)
    page.wait_for_timeout(1500)
    page.screenshot(path=str(artifacts / "43-view-focus-frame.png"))
    page.get_by_test_id("camera-fit").click()
    page.wait_for_timeout(1500)
    page.screenshot(path=str(artifacts / "44-view-fit.png"))
    page.close()


@pytest.fixture(scope="module")
def laser_studio(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Studio]:
    _require()
    target = tmp_path_factory.mktemp("e2e-replay") / "laser_tracing"
    shutil.copytree(LASER_TRACING, target)
    server = Studio(target)
    try:
        yield server
    finally:
        server.close()


def _run_past(studio: Studio, t: float) -> LiveFrame:
    """Run laser_tracing in real time past ``t``; the first live frame at or after it."""
    seen: list[LiveFrame] = []

    def watch(frame: LiveFrame) -> None:
        if not seen and frame.snapshot.time >= t - 1e-9:
            seen.append(frame)

    runner = studio.session.runner
    runner.publish_listeners.append(watch)
    try:
        studio.session.submit("start", lambda r: r.start()).result(30)
        deadline = time.monotonic() + 120
        while studio.session.frame.snapshot.time < t + 1.0:
            assert time.monotonic() < deadline
            time.sleep(0.05)
        studio.session.submit("pause", lambda r: r.pause()).result(30)
    finally:
        runner.publish_listeners.remove(watch)
    return seen[0]


@pytest.mark.slow
def test_the_timeline_scrubbed_to_5_s_shows_the_live_run_at_5_s(
        laser_studio: Studio, browser: Any, artifacts: Path) -> None:
    page = _open(laser_studio, browser)
    live = _run_past(laser_studio, 5.0)
    page.get_by_test_id("replay-tab").click()
    page.get_by_test_id("replay-extent").get_by_text("frames").wait_for()
    page.get_by_test_id("replay-time").fill("5")
    page.get_by_test_id("replay-cursor").get_by_text("t = 5.000 s").wait_for()
    # the active states
    chips = page.get_by_test_id("replay-states").locator(".chip")
    chips.first.wait_for()
    assert sorted(chips.all_inner_texts()) == sorted(live.fsm_states)
    # the plot's cursor at the live values of 5 s
    table = next(t for t in live.snapshot.tasks if t.name == "CC_LaserOnTable")
    page.get_by_test_id("replay-task").select_option("CC_LaserOnTable")
    deadline = time.monotonic() + 20
    while True:
        cursor = page.evaluate("() => window.__replayCursor || null")
        if cursor and cursor["task"] == "CC_LaserOnTable" and abs(cursor["t"] - 5.0) < 1e-6:
            break
        assert time.monotonic() < deadline, f"the plot cursor is at {cursor}"
        page.wait_for_timeout(100)
    assert np.allclose(cursor["y"], table.y, atol=1e-12)
    assert np.allclose(cursor["yd"], table.yd, atol=1e-12)
    values = page.get_by_test_id("replay-values").inner_text()
    assert f"x: y {table.y[0]:.4f}" in values
    # the 3D view: the robot at its live pose of 5 s
    link = live.snapshot.link_poses["LeftArm"]["panda_link7"][:3, 3]
    handle = laser_studio.mirror.handles["/robots/LeftArm/panda_link7"]
    deadline = time.monotonic() + 20
    while not np.allclose(handle.position, link, atol=1e-9):
        assert time.monotonic() < deadline, "the 3D view does not show the pose of 5 s"
        page.wait_for_timeout(100)
    page.wait_for_timeout(1500)
    page.screenshot(path=str(artifacts / "45-replay-at-5s.png"))
    # the live plots: a cursor line at the replay's time
    page.get_by_test_id("plots-tab").click()
    bodies = page.locator("[data-plot]")
    bodies.first.wait_for()
    assert bodies.count() >= 3
    for i in range(bodies.count()):
        assert float(bodies.nth(i).get_attribute("data-replay-t")) == pytest.approx(5.0, abs=1e-9)
    page.wait_for_timeout(500)
    page.screenshot(path=str(artifacts / "45b-plots-with-replay-cursor.png"))
    page.get_by_test_id("replay-tab").click()
    # scrub back and forth, then back to live
    page.get_by_test_id("replay-time").fill("2")
    page.get_by_test_id("replay-cursor").get_by_text("t = 2.000 s").wait_for()
    page.get_by_test_id("replay-live").click()
    deadline = time.monotonic() + 20
    now = laser_studio.session.frame.snapshot.link_poses["LeftArm"]["panda_link7"][:3, 3]
    while not np.allclose(handle.position, now, atol=1e-9):
        assert time.monotonic() < deadline, "Live should show the running session again"
        page.wait_for_timeout(100)
    page.get_by_test_id("plots-tab").click()
    assert page.locator("[data-plot]").first.get_attribute("data-replay-t") is None  # live
    page.close()


@pytest.mark.slow
def test_the_3d_view_beside_a_workspace_is_remembered(
        studio: Studio, browser: Any, artifacts: Path) -> None:
    page = _open(studio, browser)
    page.evaluate("() => localStorage.removeItem('itasc.layout.v1')")
    page.get_by_test_id("workspace-skills").click()
    host = page.get_by_test_id("viewer-host")
    assert host.evaluate("(el) => getComputedStyle(el).visibility") == "hidden"
    page.get_by_test_id("toggle-view-beside").click()
    page.get_by_test_id("beside-view").wait_for()
    page.wait_for_timeout(800)
    slot = page.get_by_test_id("viewer-slot-beside").bounding_box()
    box = host.bounding_box()
    assert host.evaluate("(el) => getComputedStyle(el).visibility") == "visible"
    assert abs(box["x"] - slot["x"]) < 2 and abs(box["width"] - slot["width"]) < 2
    page.screenshot(path=str(artifacts / "46-skills-with-view.png"))
    page.reload()
    page.get_by_test_id("beside-view").wait_for()  # remembered (#skills, localStorage)
    assert "skills" in page.evaluate("() => localStorage.getItem('itasc.layout.v1')")
    page.get_by_test_id("workspace-teach").click()
    assert page.get_by_test_id("beside-view").count() == 0
    page.get_by_test_id("toggle-view-beside").click()
    page.get_by_test_id("beside-view").wait_for()
    page.wait_for_timeout(800)
    page.screenshot(path=str(artifacts / "47-teach-with-view.png"))
    page.close()


@pytest.mark.slow
def test_holdstill_shows_as_an_intended_end_without_warnings(
        laser_studio: Studio, browser: Any, artifacts: Path) -> None:
    """The laser project's HoldStill states are marked end: true: the skill graph says so
    and the editor gives no "no way out" warning (it gave three)."""
    page = browser.new_page(viewport={"width": 1500, "height": 950})
    page.set_default_timeout(TIMEOUT_MS)
    page.goto(laser_studio.url + "/#skills")
    page.get_by_test_id("skill-editor").wait_for()
    page.get_by_test_id("skill-level-laser_tracing").click()
    page.get_by_test_id("skill-end-HoldStill").wait_for()
    assert page.get_by_test_id("skill-end-HoldStill").inner_text().strip() in ("(end)", "✓ done")
    page.wait_for_timeout(1500)  # the validation's answer
    assert page.get_by_test_id("skill-issue").filter(has_text="no way out").count() == 0
    page.get_by_test_id("skill-node-HoldStill").click()
    assert page.get_by_test_id("skill-state-end").is_checked()
    page.screenshot(path=str(artifacts / "48-holdstill-intended-end.png"))
    page.close()
