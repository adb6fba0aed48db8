"""The robot inspector's joint weights Wq in a real browser: a weight and a lock go to the
running session (next tick) and into the draft."""

from __future__ import annotations

from typing import Any

import pytest

TIMEOUT_MS = 90_000  # the shared machine can be very loaded


@pytest.mark.slow
def test_joint_weight_and_lock_in_the_robot_inspector(studio: Any, browser: Any) -> None:
    page = browser.new_page(viewport={"width": 1500, "height": 950})
    page.set_default_timeout(TIMEOUT_MS)
    page.goto(studio.url + "/")
    page.locator('[data-tree="robot:Robot"]').click()
    table = page.get_by_test_id("joint-weights")
    field = table.get_by_test_id("wq-panda_joint1")
    field.wait_for()
    assert field.input_value() == "1"
    field.fill("0")
    field.press("Enter")
    table.get_by_role("alert").get_by_text("must be a number > 0").wait_for()
    field.fill("20")
    field.press("Enter")
    page.get_by_test_id("unsaved").wait_for()  # the draft follows

    def robot() -> Any:
        return next(r for r in studio.session.spec.robots if r.name == "Robot")

    for _ in range(100):
        if (robot().joint_weights or {}).get("panda_joint1") == 20.0:
            break
        page.wait_for_timeout(100)
    assert robot().joint_weights["panda_joint1"] == 20.0
    table.get_by_test_id("lock-panda_joint7").click()  # checked once the session answered
    for _ in range(100):
        if robot().locked_joints == ["panda_joint7"]:
            break
        page.wait_for_timeout(100)
    assert robot().locked_joints == ["panda_joint7"]
    page.wait_for_function(
        "() => document.querySelector('[data-testid=\"lock-panda_joint7\"]').checked"
    )
    page.close()
