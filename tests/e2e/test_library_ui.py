"""Task packages in a real browser: export trace_line's task as a package from the Library
(the download is captured), import it into a second studio on keep_distance by upload,
bind its roles to that project's object frames, set a parameter, import, and see the task
in the scene tree and running."""

from __future__ import annotations

import io
import json
import time
import urllib.request
import zipfile
from pathlib import Path
from typing import Any

import pytest
import yaml

TIMEOUT_MS = 60_000  # generous: the machine may be busy


def get_json(url: str) -> Any:
    with urllib.request.urlopen(url, timeout=10) as response:
        return json.loads(response.read())


def streamed_y(studio: Any, cc: str) -> list[float] | None:
    """The latest published y of ``cc`` in the studio's session (None: not streamed)."""
    task = next((t for t in studio.session.frame.snapshot.tasks if t.name == cc), None)
    return None if task is None else [float(v) for v in task.y]


@pytest.mark.slow
def test_export_a_package_and_import_it_into_another_project(
    studio: Any, keep_distance_studio: Any, browser: Any, artifacts: Path, tmp_path: Path
) -> None:
    # ---- export from trace_line, in its Library
    page = browser.new_page(viewport={"width": 1500, "height": 950}, accept_downloads=True)
    page.set_default_timeout(TIMEOUT_MS)
    page.goto(studio.url + "/#library")
    page.get_by_test_id("workspace-library-view").wait_for()
    page.locator('[data-task="VKC_TraceLine"]').wait_for()
    page.get_by_test_id("export-version").fill("1.2.0")
    with page.expect_download() as download_info:
        page.get_by_test_id("export-VKC_TraceLine").click()
    download = download_info.value
    assert download.suggested_filename == "TraceLine-1.2.0.zip"
    package = tmp_path / download.suggested_filename
    download.save_as(str(package))
    with zipfile.ZipFile(io.BytesIO(package.read_bytes())) as archive:
        manifest = yaml.safe_load(archive.read("task.yaml"))
    assert manifest["name"] == "TraceLine" and manifest["version"] == "1.2.0"
    assert manifest["constraint_controllers"][0]["name"] == "CC_{task}"
    page.get_by_test_id("library-notice").get_by_text("TraceLine-1.2.0.zip").wait_for()
    # the exported package is listed under Task packages too, ready to import
    listed = page.locator('[data-package="exported: TraceLine-1.2.0.zip"]')
    listed.get_by_test_id("package-source").get_by_text("exported here").wait_for()
    assert "TraceLine" in listed.inner_text() and "1.2.0" in listed.inner_text()
    page.screenshot(path=str(artifacts / "library-01-export.png"))
    page.close()

    # ---- import into keep_distance, in its Library
    keep = keep_distance_studio
    assert get_json(keep.url + "/api/project")["tasks"] == []
    page = browser.new_page(viewport={"width": 1500, "height": 950})
    page.set_default_timeout(TIMEOUT_MS)
    page.goto(keep.url + "/#library")
    page.get_by_test_id("project-name").get_by_text("keep_distance").wait_for()
    page.get_by_test_id("import-file").set_input_files(str(package))
    dialog = page.get_by_test_id("import-dialog")
    dialog.get_by_text("Import task package TraceLine").wait_for()
    # the roles are unbound: the dry run says so at each role; a bad value at its field
    role_o1 = dialog.locator('[data-field="o1"]')
    role_o1.get_by_text("choose the object frame for role o1").wait_for()
    dialog.locator('[data-field="o2"]').wait_for()
    dialog.locator("#import-param-kp").fill("-1")
    dialog.locator('[data-field="kp"]').get_by_text("must be ≥ 0").wait_for()
    page.wait_for_timeout(600)  # a dry run with the other fields has answered
    assert role_o1.is_visible()  # every problem at once
    assert dialog.get_by_test_id("import-submit").is_disabled()
    # the role selects offer this project's object frames, with the role's description
    options = dialog.locator("#import-role-o1 option").all_inner_texts()
    assert {"tool", "ball_center", "top_table"} <= set(options)
    dialog.get_by_text("object frame where the VKC starts").first.wait_for()
    page.screenshot(path=str(artifacts / "library-02-import-errors.png"))

    dialog.locator("#import-role-o1").select_option("tool")
    dialog.locator("#import-role-o2").select_option("top_table")
    dialog.locator("#import-param-kp").fill("10")
    # a name whose VKC the project has: refused at the name, in the studio's words (the
    # request's field name as_name is not shown)
    dialog.locator("#import-as_name").fill("Distance")
    name_error = dialog.locator('.error[data-field="as_name"]')
    name_error.get_by_text("VKC_Distance").wait_for()
    assert "task name" in name_error.inner_text()
    assert "as_name" not in dialog.inner_text()
    dialog.locator("#import-as_name").fill("Line")
    dialog.locator("#import-param-kp").fill("10")
    dialog.locator("#import-param-priority").fill("3")
    dialog.locator("#import-param-trajectory-speed").fill("0.05")
    preview = dialog.get_by_test_id("import-preview")
    preview.get_by_text("VKC_Line").wait_for()
    preview.get_by_text("CC_Line").wait_for()
    assert "tool → top_table" in preview.inner_text()
    assert "priority 3" in preview.inner_text()
    page.wait_for_function(
        "() => !document.querySelector('[data-testid=import-submit]').disabled")
    assert not (keep.project_dir / "packages").exists()  # the preview wrote nothing
    page.screenshot(path=str(artifacts / "library-03-import-preview.png"))
    dialog.get_by_test_id("import-submit").click()
    dialog.wait_for(state="detached")
    page.get_by_test_id("library-notice").get_by_text("imported Line").wait_for()

    # written into keep_distance's folder, with the parameters set in the dialog
    saved = yaml.safe_load((keep.project_dir / "project.yaml").read_text())
    assert saved["tasks"] == [{
        "name": "Line", "package": "packages/Line", "version": "1.2.0",
        "bind": {"o1": "tool", "o2": "top_table"},
        "set": {"priority": 3, "trajectory.speed": 0.05},
    }]
    specs = {t["spec"]["name"]: t["spec"] for t in get_json(keep.url + "/api/tasks")}
    assert specs["CC_Line"]["trajectory"]["speed"] == 0.05 and specs["CC_Line"]["priority"] == 3
    # the library lists the package folder, imported as Line; the draft equals the file
    page.locator('[data-package="packages/Line"]').get_by_text("imported as Line").wait_for()
    assert page.get_by_test_id("unsaved").count() == 0

    # ---- running: started from the toolbar here (the 3D view, hidden, draws nothing)
    page.get_by_test_id("start").click()
    page.get_by_test_id("state").get_by_text("running").wait_for()
    page.get_by_test_id("running-Line").wait_for()
    first = streamed_y(keep, "CC_Line")
    assert first is not None and len(first) == 6
    deadline = time.monotonic() + 30
    while True:  # the imported line is being traced: its y moves
        now = streamed_y(keep, "CC_Line")
        assert now is not None
        if max(abs(a - b) for a, b in zip(now, first, strict=True)) > 1e-3:
            break
        assert time.monotonic() < deadline, f"CC_Line did not move: {first} -> {now}"
        page.wait_for_timeout(200)
    page.screenshot(path=str(artifacts / "library-05-library-running.png"))

    # ---- the task in the scene tree, live, and in the plots
    page.get_by_test_id("workspace-design").click()
    tree_item = page.locator('[data-tree="task:Line"]')
    tree_item.wait_for()
    assert "tool → top_table" in tree_item.inner_text()
    assert "CC_Line" in tree_item.inner_text()
    assert "not running" not in tree_item.inner_text()
    tree_item.locator(".mark.live").wait_for()
    assert "CC_Line" in page.get_by_test_id("plot-task").locator("option").all_inner_texts()
    page.get_by_test_id("plot-task").select_option("CC_Line")
    page.wait_for_timeout(1500)  # the plots draw
    page.screenshot(path=str(artifacts / "library-04-imported-running.png"))
    page.get_by_test_id("stop").click()
    page.get_by_test_id("state").get_by_text("running").wait_for(state="detached")
    page.close()
