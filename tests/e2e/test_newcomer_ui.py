"""A newcomer's first hour in a real browser (issue 20): the start panel, a new empty project,
then robot start pose, object, two frames, a ready-chain VKC and a CC at priority 2 made with
the UI only — no segment name typed — Start (after the start pose's reachability check),
tune Kp with typed numbers (a typo never reaches the robot), Save. One server for the module
(a projects root holding trace_line and the two laser projects); the steps run in order."""

from __future__ import annotations

import shutil
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml
from conftest import ROOT, Studio, _require

TIMEOUT_MS = 90_000  # the machine is shared: generous, these are not speed checks

SET_RANGE = """(el, v) => {
  const setter = Object.getOwnPropertyDescriptor(HTMLInputElement.prototype, 'value').set;
  setter.call(el, String(v));
  el.dispatchEvent(new Event('input', {bubbles: true}));
}"""

#: trace_line's start pose: the tool above the table, pointing down
START_Q = [-0.08197, -0.39602, -0.25369, -2.41234, -0.10797, 2.02545, 0.51619]


@pytest.fixture(scope="module")
def newcomer_root(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Studio]:
    """The studio on trace_line in a projects root beside laser_tracing and
    laser_tracing_uncertain (the start panel lists them)."""
    _require()
    root = tmp_path_factory.mktemp("e2e-newcomer")
    for name in ("trace_line", "laser_tracing", "laser_tracing_uncertain"):
        shutil.copytree(ROOT / "projects" / name, root / name)
    server = Studio(root / "trace_line")
    try:
        yield server
    finally:
        server.close()


def new_page(browser: Any) -> Any:
    """A page whose 3D view is a placeholder: these tests do not look at it, and viser's
    client under software WebGL would slow every step down (it runs in the page's thread)."""
    page = browser.new_page(viewport={"width": 1500, "height": 950})
    page.set_default_timeout(TIMEOUT_MS)
    page.route("**/viewer/", lambda route: route.fulfill(
        body="<p>(the 3D view is not drawn in this test)</p>", content_type="text/html"))
    return page


@pytest.fixture(scope="module")
def newcomer_page(browser: Any) -> Iterator[Any]:
    """One page for the newcomer's path (its draft lives in the page until saved)."""
    page = new_page(browser)
    try:
        yield page
    finally:
        page.close()


def wait_until(predicate: Any, what: str, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


def pick(dialog: Any, field: str, option: str) -> list[str]:
    """Open the searchable select ``field`` (a click, no typing) and click ``option``;
    returns the options it offered."""
    dialog.locator(f"#{field}").click()
    listbox = dialog.locator(f"#{field}-list")
    listbox.locator(f'[data-option="{option}"]').wait_for()
    offered = [o.get_attribute("data-option") for o in listbox.locator("[data-option]").all()]
    listbox.locator(f'[data-option="{option}"]').click()
    assert dialog.locator(f"#{field}").input_value() == option
    return [o for o in offered if o]


def error_norm(page: Any, task: str) -> list[float]:
    data = page.evaluate(f"() => window.__studio && window.__studio.plots['e-{task}']")
    if not data:
        return []
    return [e for e in data["cols"].get("‖e‖", []) if e is not None]


@pytest.mark.slow
def test_start_panel_and_a_new_project_without_a_blank_page(
    newcomer_root: Any, browser: Any, artifacts: Path
) -> None:
    page = new_page(browser)
    page.goto(newcomer_root.url + "/")
    panel = page.get_by_test_id("start-panel")  # nothing selected on first open: the panel
    panel.locator('[data-example="laser_tracing_uncertain"]').wait_for()
    lines = {name: panel.locator(f'[data-example="{name}"] .one-line').inner_text()
             for name in ("trace_line", "laser_tracing", "laser_tracing_uncertain")}
    assert all(lines.values()) and len(set(lines.values())) == 3, lines  # one line each, apart
    assert "Kalman" in lines["laser_tracing_uncertain"], lines
    panel.get_by_test_id("start-tutorial-trace_line").wait_for()   # the tutorials, outside Teach
    panel.get_by_test_id("start-tutorial-laser_tracing").wait_for()
    # the missed-deadlines figure says what it means
    page.get_by_test_id("missed").locator('[data-term="missed deadlines"]').click()
    page.get_by_test_id("glossary-missed deadlines").get_by_text("finishes after its deadline",
                                                                  exact=False).wait_for()
    page.get_by_test_id("glossary").get_by_role("button", name="close").click()
    # the draft differs from the run, but idle at t = 0 there is no run to take into it
    page.locator('[data-tree="solver:Solver"]').click()
    page.locator("#solver-type").select_option("weighted_qp")
    page.get_by_test_id("run-differs").get_by_text("differs", exact=False).wait_for()
    page.get_by_test_id("unsaved").wait_for()
    page.get_by_test_id("open-start").click()
    panel.wait_for()
    page.screenshot(path=str(artifacts / "newcomer-01-start-panel.png"))
    assert page.get_by_test_id("take-run").count() == 0

    # New… from the start panel; while the server switches the page says so (never blank)
    # and the 3D view is set aside
    held: list[Any] = []
    page.route("**/api/studio/new", lambda route: held.append(route))
    panel.get_by_test_id("start-new").click()
    dialog = page.get_by_test_id("new-project-dialog")
    dialog.locator("#new-project-name").fill("cell")
    dialog.locator("#new-project-template").select_option("empty")
    dialog.get_by_test_id("discard-draft").check()
    dialog.get_by_test_id("confirm-new").click()
    page.get_by_test_id("switching").get_by_text("Opening cell").wait_for()
    while not held:
        page.wait_for_timeout(50)
    assert page.get_by_test_id("viewer").get_attribute("src") == "about:blank"
    page.screenshot(path=str(artifacts / "newcomer-02-switching.png"))
    held[0].continue_()
    page.unroute("**/api/studio/new")
    page.get_by_test_id("project-name").get_by_text("cell").wait_for()
    page.locator('[data-tree="robot:Robot"]').wait_for()
    with urllib.request.urlopen(newcomer_root.url + "/", timeout=10) as response:
        assert "Loading iTaSC Studio" in response.read().decode()  # before the script runs
    assert newcomer_root.session.spec.name == "cell"
    page.close()


@pytest.mark.slow
def test_newcomer_builds_a_task_without_typing_a_segment(
    newcomer_root: Any, newcomer_page: Any, artifacts: Path
) -> None:
    session = newcomer_root.session
    assert session.spec.name == "cell"  # the test before made it
    page = newcomer_page
    page.goto(newcomer_root.url + "/")
    page.locator('[data-tree="robot:Robot"]').click()

    # the empty template's start pose, explained and set with joint sliders
    pose = page.get_by_test_id("start-pose")
    pose.get_by_text("the model's home pose", exact=False).wait_for()
    assert pose.locator('input[type="range"]').count() == 7
    for i, value in enumerate(START_Q):
        page.get_by_test_id(f"start-q-{i}").evaluate(SET_RANGE, value)
    page.get_by_test_id("start-q-value-3").get_by_text("-2.4", exact=False).wait_for()

    # an object: a table in front of the robot
    page.locator('button[title="Add an object"]').click()
    dialog = page.get_by_test_id("add-object-dialog")
    dialog.locator("#add-object-name").fill("Desk")
    dialog.locator("#add-object-model").select_option("table")
    dialog.locator("#add-object-base-xyz").fill("0.4, 0, 0")
    dialog.locator("#add-object-parameters-size").fill("0.6, 0.8")
    dialog.locator("#add-object-parameters-height").fill("0.3")
    dialog.get_by_test_id("add-submit").click()
    page.locator('[data-tree="object:Desk"]').wait_for()

    # two object frames, their links picked from lists: the robot's links (no joints), the
    # table's segments read from its model (the table is not running yet)
    page.get_by_test_id("add-frame").click()
    dialog = page.get_by_test_id("add-frame-dialog")
    dialog.locator("#add-frame-name").fill("tool")
    dialog.locator("#add-frame-body").select_option("Robot")
    offered = pick(dialog, "add-frame-segment", "panda_hand_tcp")
    assert "panda_link8" in offered and not [o for o in offered if "joint" in o], offered
    page.screenshot(path=str(artifacts / "newcomer-03-segment-list.png"))
    dialog.get_by_test_id("add-submit").click()
    page.locator('[data-tree="frame:tool"]').wait_for()
    page.get_by_test_id("add-frame").click()
    dialog = page.get_by_test_id("add-frame-dialog")
    dialog.locator("#add-frame-name").fill("desk_top")
    dialog.locator("#add-frame-body").select_option("Desk")
    assert pick(dialog, "add-frame-segment", "top") == ["base", "top"]
    dialog.get_by_test_id("add-submit").click()
    page.locator('[data-tree="frame:desk_top"]').wait_for()

    # a VKC with a ready chain: no joint table (it is only for custom chains)
    page.get_by_test_id("add-vkc").click()
    dialog = page.get_by_test_id("add-vkc-dialog")
    dialog.locator("#add-vkc-name").fill("VKC_Reach")
    dialog.locator("#add-vkc-o1").select_option("tool")
    dialog.locator("#add-vkc-o2").select_option("desk_top")
    assert dialog.locator("#add-vkc-chain").input_value() == "cartesian"
    assert dialog.get_by_test_id("joint-table").count() == 0
    dialog.locator("#add-vkc-chain").select_option("custom")
    dialog.get_by_test_id("joint-table").wait_for()
    dialog.locator("#add-vkc-chain").select_option("cartesian")
    dialog.get_by_test_id("joint-table").wait_for(state="detached")
    dialog.get_by_test_id("add-submit").click()
    page.locator('[data-tree="vkc:VKC_Reach"]').wait_for()
    page.get_by_test_id("inspector").get_by_text("VKC_Reach").first.wait_for()
    assert page.get_by_test_id("joint-table").count() == 0  # nor in the inspector

    # a CC at priority 2: the table centre 3 cm off where the tool starts
    page.get_by_test_id("add-cc").click()
    dialog = page.get_by_test_id("add-cc-dialog")
    dialog.locator("#add-cc-name").fill("CC_Reach")
    dialog.locator("#add-cc-vkc").select_option("VKC_Reach")
    for output in ("x", "y", "z"):
        dialog.locator(f'input[data-option="{output}"]').check()
    assert dialog.locator("#add-cc-priority").input_value() == "2"
    dialog.locator("#add-cc-kp").fill("2")
    dialog.locator("#add-cc-trajectory-type").select_option("setpoint")
    dialog.locator("#add-cc-trajectory-value").fill("0, -0.12, 0.06")
    page.screenshot(path=str(artifacts / "newcomer-04-cc.png"))
    dialog.get_by_test_id("add-submit").click()
    page.locator('[data-tree="cc:CC_Reach"]').wait_for()

    # the start pose reaches the target (checked in the robot's inspector, off-line)
    page.locator('[data-tree="robot:Robot"]').click()
    page.get_by_test_id("check-reach").click()
    result = page.get_by_test_id("reach-result")
    result.wait_for()
    page.screenshot(path=str(artifacts / "newcomer-05-reach.png"))
    assert result.get_attribute("data-reachable") == "true", result.inner_text()


@pytest.mark.slow
def test_newcomer_starts_tunes_and_saves(newcomer_root: Any, newcomer_page: Any,
                                         artifacts: Path) -> None:
    session = newcomer_root.session
    page = newcomer_page  # the draft the test before built
    page.locator('[data-tree="cc:CC_Reach"]').wait_for()

    # Start: the pose changed, so it is checked again, then the draft runs
    page.get_by_test_id("start").click()
    page.get_by_test_id("state").get_by_text("running").wait_for()
    assert page.get_by_test_id("reach-warning").count() == 0
    q0 = session.spec.robots[0].q
    assert q0 is not None and abs(q0[3] - START_Q[3]) < 0.02
    wait_until(lambda: len(error_norm(page, "CC_Reach")) > 20, "the error plot")
    e = error_norm(page, "CC_Reach")
    first = max(e[:5])
    assert 0.02 < first < 0.1, e[:5]  # from the start pose set (home would be ~0.2 m off)
    wait_until(lambda: error_norm(page, "CC_Reach")[-1] < 0.3 * first, "the error to fall")

    # tune: a typo never reaches the robot; a complete value goes on Enter
    page.locator('[data-tree="cc:CC_Reach"]').click()
    kp_field = page.get_by_test_id("kp-field")
    kp_field.click()
    kp_field.press("Control+a")
    page.keyboard.type("-5")  # over the selected 2: "-" then "-5", never 25 nor 5
    page.get_by_test_id("kp-field-error").get_by_text("≥ 0", exact=False).wait_for()
    kp_field.press("Control+a")
    kp_field.press("Backspace")  # cleared: not Kp = 0
    page.get_by_test_id("kp-field-error").wait_for()
    page.keyboard.type("5")
    page.wait_for_timeout(600)
    assert session.spec.constraint_controllers[0].kp == 2.0  # nothing sent while typing
    kp_field.press("Enter")
    wait_until(lambda: session.spec.constraint_controllers[0].kp == 5.0, "Kp = 5 live")
    page.get_by_test_id("live-kp").get_by_text("5", exact=True).wait_for()
    page.screenshot(path=str(artifacts / "newcomer-06-tuned.png"))

    # save: the file holds what was built, the start pose included
    page.locator("body").click(position={"x": 5, "y": 940})
    page.keyboard.press("Control+s")
    save = page.get_by_test_id("save-dialog")
    save.get_by_test_id("save-diff").wait_for()
    save.get_by_test_id("confirm-save").click()
    save.wait_for(state="detached")
    page.get_by_test_id("save-default").click()  # the tuned Kp as the default
    page.wait_for_function("() => !document.title.startsWith('●')")
    data = yaml.safe_load((newcomer_root.project_dir.parent / "cell" / "project.yaml")
                          .read_text())
    assert [o["name"] for o in data["objects"]] == ["Desk"]
    assert {f["name"]: f["segment"] for f in data["object_frames"]} == {
        "tool": "panda_hand_tcp", "desk_top": "top"}
    vkc = data["virtual_kinematic_chains"][0]
    assert vkc.get("chain", "cartesian") == "cartesian" and "joints" not in vkc
    cc = data["constraint_controllers"][0]
    assert cc["priority"] == 2 and cc["kp"] == pytest.approx(5.0)
    assert data["robots"][0]["q"] == pytest.approx(START_Q, abs=0.02)
    page.get_by_test_id("stop").click()


def test_the_solver_select_lists_the_engines_registry(
    newcomer_root: Any, browser: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The solver types offered are :data:`studio.solvers.SOLVERS`' names, in its order: a
    solver registered in the engine (here one only this test adds) is offered with its
    summary, and no edit of the studio."""
    import studio.solvers as solvers
    from studio.solvers.cascade_qp import CascadeQPSolver

    class ExtraSolver(CascadeQPSolver):
        """A solver only this test registers."""

    monkeypatch.setitem(solvers.SOLVERS, "extra_qp", ExtraSolver)
    page = new_page(browser)
    try:
        page.goto(newcomer_root.url + "/")
        page.locator('[data-tree="solver:Solver"]').click()
        select = page.locator('#solver-type[data-loaded="true"]')
        select.wait_for()
        offered = [o.inner_text() for o in select.locator("option").all()]
        assert offered == list(solvers.SOLVERS), offered
        select.select_option("extra_qp")
        summary = page.get_by_test_id("solver-summary")
        summary.get_by_text("A solver only this test registers.", exact=False).wait_for()
        assert "joint limits" in summary.inner_text()
        assert page.get_by_test_id("solver-priorities").locator("b").inner_text() == "strict"
    finally:
        page.close()
