"""A project whose skill file fails the engine's checks opens in the studio with its skills
off: a banner says so, the skill editor lists the problems, and fixing the file in the
editor turns the skills on (the banner goes, the FSM runs)."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from conftest import TRACE_LINE, Studio, _require

TIMEOUT_MS = 30_000
BROKEN = """\
# a composite task whose transition names a state that does not exist
format: 1
kind: composite_task
name: two_steps
events:
  external: [e_next]
initial: Tracing
states:
  - name: Tracing
    transitions:
      - {event: e_next, target: Holdin}
  - name: Holding
"""


@pytest.fixture(scope="module")
def broken_studio(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Studio]:
    _require()
    target = tmp_path_factory.mktemp("e2e-skills-off") / "trace_line"
    shutil.copytree(TRACE_LINE, target)
    (target / "skills").mkdir()
    (target / "skills" / "composite_task.yaml").write_text(BROKEN)
    server = Studio(target)
    try:
        yield server
    finally:
        server.close()


def test_fix_broken_skills_in_the_editor(
    broken_studio: Studio, browser: Any, artifacts: Path
) -> None:
    page = browser.new_page(viewport={"width": 1500, "height": 950})
    page.set_default_timeout(TIMEOUT_MS)
    page.goto(broken_studio.url + "/")
    banner = page.get_by_test_id("skills-off")
    banner.wait_for()
    assert "skills off: 2 problems in skills/composite_task.yaml" in banner.inner_text()
    banner.locator("summary").click()
    assert "skills/composite_task.yaml:11:" in banner.inner_text()
    page.screenshot(path=str(artifacts / "skills-off-01-banner.png"))

    page.goto(broken_studio.url + "/#skills")
    page.get_by_test_id("skill-editor").wait_for()
    issue = page.get_by_test_id("skill-issue").filter(has_text="'Holdin'")
    issue.first.wait_for()
    page.screenshot(path=str(artifacts / "skills-off-02-editor.png"))
    issue.first.click()
    page.get_by_test_id("skill-target").select_option("Holding")
    page.get_by_test_id("skill-valid").wait_for()
    page.get_by_test_id("skill-save").click()
    page.get_by_test_id("skill-message").filter(has_text="reloaded the skills").wait_for()
    banner.wait_for(state="detached")
    assert "target: Holding}" in (
        broken_studio.project_dir / "skills" / "composite_task.yaml").read_text()
    assert broken_studio.session.skills_off is None
    broken_studio.session.submit("step", lambda r: r.step(3)).result(20)
    page.locator('[data-testid="skill-node-Tracing"][data-active="true"]').wait_for()
    page.screenshot(path=str(artifacts / "skills-off-03-fixed.png"))
