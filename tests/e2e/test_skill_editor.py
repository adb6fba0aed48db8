"""The skill editor in a real browser: on laser_tracing with an empty composite task, build
the manual's composite-task FSM (TraceFigureOnTable → TraceFigureOnTableAndBarrel →
HoldStill, with their entry sends and after / e_next transitions) with clicks, drags and
typing only, save it, check the file, run, and watch the highlighted state follow."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

TIMEOUT_MS = 30_000
STATES = ("TraceFigureOnTable", "TraceFigureOnTableAndBarrel", "HoldStill")
ENTRY = {
    "TraceFigureOnTable": ["e_traceCircleOnTable"],
    "TraceFigureOnTableAndBarrel": ["e_traceCircleOnTable", "e_traceSquareOnBarrel"],
    "HoldStill": ["e_holdStill"],
}


def add_state(page: Any, name: str) -> None:
    page.get_by_test_id("skill-add-state").click()
    field = page.get_by_test_id("skill-state-name")
    field.fill(name)
    field.press("Enter")
    page.get_by_test_id(f"skill-node-{name}").wait_for()
    for i, event in enumerate(ENTRY[name]):
        page.get_by_test_id("skill-entry-add").click()
        # the first action of the vocabulary is `send`; its one parameter is the event
        assert page.get_by_test_id(f"skill-entry-{i}-kind").input_value() == "send"
        event_field = page.get_by_test_id(f"skill-entry-{i}-event")
        event_field.fill(event)
        event_field.press("Enter")


def stable_box(page: Any, locator: Any) -> dict[str, float]:
    """The bounding box of ``locator`` once the graph stopped moving (it fits the view after
    every change of the layout)."""
    box = locator.bounding_box()
    for _ in range(50):
        page.wait_for_timeout(120)
        again = locator.bounding_box()
        if again == box and box is not None:
            return dict(box)
        box = again
    raise AssertionError("the graph did not settle")


def connect(page: Any, source: str, target: str) -> None:
    """Drag from the source state's right handle to the target state's left handle (a drag
    on the 2-core test machine is sometimes missed under load: up to three tries, each one
    checked by the edge it creates)."""
    start = page.locator(f'.react-flow__node[data-id="{source}"] .react-flow__handle-right')
    end = page.locator(f'.react-flow__node[data-id="{target}"] .react-flow__handle-left')
    edges = page.locator(".react-flow__edge")
    before = edges.count()
    for attempt in range(3):
        if attempt:
            print(f"drag {source} → {target}: try {attempt + 1}")
        a, b = stable_box(page, start), stable_box(page, end)
        page.mouse.move(a["x"] + a["width"] / 2, a["y"] + a["height"] / 2)
        page.mouse.down()
        for k in range(1, 11):
            x = a["x"] + a["width"] / 2 + (b["x"] - a["x"]) * k / 10
            y = a["y"] + a["height"] / 2 + (b["y"] - a["y"]) * k / 10
            page.mouse.move(x, y)
            page.wait_for_timeout(20)
        page.mouse.up()
        for _ in range(30):
            if edges.count() > before:
                page.get_by_test_id("skill-transition-form").wait_for()
                assert edges.count() == before + 1
                return
            page.wait_for_timeout(100)
    raise AssertionError(f"dragging {source} → {target} made no transition")


def timed(page: Any, seconds: float) -> None:
    page.get_by_test_id("skill-trigger").select_option("after")
    field = page.get_by_test_id("skill-after")
    field.fill(f"{seconds:g}")
    field.press("Enter")


def on_event(page: Any, event: str) -> None:
    field = page.get_by_test_id("skill-event")
    field.fill(event)
    field.press("Enter")


#: Installs ``window.flashedEdges``: the ids of the skill graph's edges that had the class
#: ``flash`` at any moment since (a MutationObserver sees each change of the DOM).
FLASH_RECORDER = """() => {
  window.flashedEdges = new Set();
  const note = () => document.querySelectorAll(".react-flow__edge.flash")
    .forEach((edge) => window.flashedEdges.add(edge.getAttribute("data-id")));
  new MutationObserver(note).observe(document.body, {
    subtree: true, childList: true, attributes: true, attributeFilter: ["class"],
  });
}"""


def wait_active(page: Any, state: str) -> None:
    page.locator(f'[data-testid="skill-node-{state}"][data-active="true"]').wait_for()


@pytest.mark.slow
def test_build_the_composite_task_save_and_run(
    laser_studio_empty_skill: Any, browser: Any, artifacts: Path
) -> None:
    studio = laser_studio_empty_skill
    page = browser.new_page(viewport={"width": 1500, "height": 950})
    page.set_default_timeout(TIMEOUT_MS)
    page.goto(studio.url + "/#skills")
    page.get_by_test_id("skill-editor").wait_for()
    page.get_by_test_id("skill-level-laser_tracing").click()
    # the empty composite task: the engine says it has no states
    page.get_by_test_id("skill-issue").filter(has_text="has no states").wait_for()
    page.screenshot(path=str(artifacts / "skills-01-empty.png"))

    for name in STATES:
        add_state(page, name)
    assert page.get_by_test_id("skill-unsaved").is_visible()
    # unreachable states are errors until the transitions exist; clicking one selects it
    issue = page.get_by_test_id("skill-issue").filter(has_text="'HoldStill' is unreachable")
    issue.click()
    assert page.get_by_test_id("skill-state-name").input_value() == "HoldStill"

    connect(page, "TraceFigureOnTable", "TraceFigureOnTableAndBarrel")
    timed(page, 6)
    connect(page, "TraceFigureOnTable", "TraceFigureOnTableAndBarrel")
    on_event(page, "e_next")
    connect(page, "TraceFigureOnTableAndBarrel", "HoldStill")
    timed(page, 10)
    connect(page, "TraceFigureOnTableAndBarrel", "HoldStill")
    on_event(page, "e_next")
    page.get_by_test_id("skill-valid").wait_for()
    page.screenshot(path=str(artifacts / "skills-02-built.png"))

    # Ctrl+S in the Skills workspace saves the skill files (not the project's save dialog)
    page.keyboard.press("Control+s")
    page.get_by_test_id("skill-message").filter(has_text="reloaded the skills").wait_for()
    assert not page.get_by_test_id("skill-unsaved").is_visible()
    assert not page.get_by_test_id("save-dialog").is_visible()

    text = (studio.project_dir / "skills" / "composite_task.yaml").read_text()
    assert text.startswith("# the composite task of the skill editor's browser test")
    data = yaml.safe_load(text)
    assert data["events"] == {"external": ["e_next"]}
    assert [s["name"] for s in data["states"]] == list(STATES)
    for state in data["states"]:
        assert [a["send"] for a in state.get("entry", [])] == ENTRY[state["name"]]
    first, second, last = data["states"]
    assert first["transitions"] == [
        {"after": 6.0, "target": "TraceFigureOnTableAndBarrel"},
        {"event": "e_next", "target": "TraceFigureOnTableAndBarrel"},
    ]
    assert second["transitions"] == [
        {"after": 10.0, "target": "HoldStill"},
        {"event": "e_next", "target": "HoldStill"},
    ]
    assert "transitions" not in last

    # run: the composite task's first state lights up; e_next moves it on, twice
    page.get_by_test_id("start").click()
    wait_active(page, "TraceFigureOnTable")
    page.screenshot(path=str(artifacts / "skills-03-running.png"))
    # every edge that flashes is noted as it happens: the flash lasts 1.5 s, which a browser
    # starved by a loaded machine may paint and clear between two polls of a locator
    page.evaluate(FLASH_RECORDER)
    page.get_by_test_id("skill-event-button-e_next").click()
    wait_active(page, "TraceFigureOnTableAndBarrel")
    # the transition taken is the one on e_next, not the timed one beside it: it flashed,
    # and it stays marked as the one taken last
    by_event, by_timer = (f'.react-flow__edge[data-id="t:TraceFigureOnTable:{i}"]' for i in (1, 0))
    page.locator(f"{by_event}.last-taken").wait_for()
    assert page.locator(f"{by_timer}.last-taken").count() == 0
    flashed = page.evaluate("() => [...window.flashedEdges]")
    assert "t:TraceFigureOnTable:1" in flashed
    assert "t:TraceFigureOnTable:0" not in flashed
    assert page.locator('[data-testid="skill-node-TraceFigureOnTable"]').get_attribute(
        "data-active"
    ) == "false"
    page.get_by_test_id("skill-event-button-e_next").click()
    wait_active(page, "HoldStill")
    page.wait_for_timeout(400)
    page.screenshot(path=str(artifacts / "skills-04-hold-still.png"))
    # the task FSM followed the composite task's events: it holds still too
    page.get_by_test_id("skill-level-TraceOnBarrel").click()
    wait_active(page, "HoldStill")
    segments = page.locator('[data-testid="skill-timeline"] .skill-timeline-seg')
    shown = {segments.nth(i).get_attribute("data-state") for i in range(segments.count())}
    assert {*STATES, "TraceSquareOnBarrel", "Waiting"} <= shown
    log = page.get_by_test_id("skill-event-log").inner_text()
    assert log.count("e_next") == 2
    page.screenshot(path=str(artifacts / "skills-05-task-fsm.png"))
    # beside the plots, the strip of the composite task's states
    assert page.get_by_test_id("skill-timeline-strip").is_visible()
    # the application level: the engine's lifecycle, read-only, its Running state lit
    page.get_by_test_id("skill-level-application").click()
    wait_active(page, "Running")
    assert page.get_by_test_id("skill-add-state").count() == 0
    page.screenshot(path=str(artifacts / "skills-06-application-level.png"))
    page.get_by_test_id("stop").click()
    page.close()
