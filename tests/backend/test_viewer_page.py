"""The viewer page as the studio serves it: viser's page with the embedding script first."""

from __future__ import annotations

from backend.viewer.page import EMBEDDING_SCRIPT, embedded_page
from backend.viewer_proxy import VISER_INDEX


def test_the_embedding_script_runs_before_visers_bundle() -> None:
    html = VISER_INDEX.read_text(encoding="utf-8")
    page = embedded_page(html)
    assert page.index(EMBEDDING_SCRIPT) < page.index("<script", page.index(EMBEDDING_SCRIPT) + 8)
    assert page.index(EMBEDDING_SCRIPT) > page.index("<head>")
    assert page.replace(EMBEDDING_SCRIPT, "") == html  # nothing else changed
    assert "WEBGL_debug_renderer_info" in EMBEDDING_SCRIPT


def test_a_page_without_a_head_gets_the_script_first() -> None:
    assert embedded_page("<p>x</p>") == EMBEDDING_SCRIPT + "<p>x</p>"
