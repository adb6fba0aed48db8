"""viser's client page as the studio embeds it: a small script runs before viser's bundle.

viser's client warns with a toast that never closes by itself ("Software WebGL rendering
detected") when the WebGL renderer's name (from the ``WEBGL_debug_renderer_info``
extension) is a software one. In the studio that toast covers part of the 3D view in every
session without a GPU (headless browsers, remote desktops), and the studio already frames
the view for such machines (a frame budget, the view isolated in its own process). The
script makes that extension unavailable to the viewer's page, so viser skips the check (as
it does in browsers without the extension); drawing does not use it. The red "WebGL
unavailable" warning, a real problem, is not touched.
"""

from __future__ import annotations

__all__ = ["EMBEDDING_SCRIPT", "embedded_page"]

#: runs in the viewer's page before viser's own script
EMBEDDING_SCRIPT = """<script>/* iTaSC Studio: no software-WebGL toast over the 3D view */
(function () {
  var hidden = "WEBGL_debug_renderer_info";
  [window.WebGLRenderingContext, window.WebGL2RenderingContext].forEach(function (type) {
    if (!type) return;
    var original = type.prototype.getExtension;
    type.prototype.getExtension = function (name) {
      return name === hidden ? null : original.call(this, name);
    };
  });
})();
</script>"""


def embedded_page(html: str) -> str:
    """viser's ``index.html`` with :data:`EMBEDDING_SCRIPT` first in its ``<head>``."""
    at = html.find("<head>")
    if at < 0:
        return EMBEDDING_SCRIPT + html
    at += len("<head>")
    return html[:at] + EMBEDDING_SCRIPT + html[at:]
