"""What the 3D view shows besides the scene, and where its camera looks: one
:class:`ViewerOptions` per session, changed from viser's GUI or over REST
(``PUT /api/studio/viewer``, ``POST /api/studio/viewer/camera``), read by the mirror at
every update."""

from __future__ import annotations

import threading
import weakref
from dataclasses import dataclass, field

from backend.session import Session

#: The camera presets: ``fit`` frames the whole scene from the default direction.
CAMERA_PRESETS = ("fit", "front", "side", "top", "iso")


@dataclass
class CameraRequest:
    """A camera move asked for (the mirror applies each new ``seq`` once, to every client).

    Attributes:
        seq: increases with every request.
        preset: one of :data:`CAMERA_PRESETS`.
        element: ``kind:name`` of the element to frame (``frame:tool``, ``object:Table``,
            ``robot:Robot``, ``vkc:…``, ``cc:…``), or None for the whole scene.
    """

    seq: int = 0
    preset: str = "fit"
    element: str | None = None


@dataclass
class ViewerOptions:
    """The 3D view's options.

    Attributes:
        show_vkc_chains: draw each VKC's virtual joints as a chain from o1 to o2.
        selected: ``kind:name`` of the element selected in the studio: only its gizmo is
            shown (an object's or an object frame's; None: no gizmo).
        camera: the latest camera request.
    """

    show_vkc_chains: bool = False
    selected: str | None = None
    camera: CameraRequest = field(default_factory=CameraRequest)

    def request_camera(self, preset: str, element: str | None) -> CameraRequest:
        """Ask the mirror to move every client's camera (a new request)."""
        if preset not in CAMERA_PRESETS:
            raise ValueError(f"preset must be one of {', '.join(CAMERA_PRESETS)}, got {preset!r}")
        self.camera = CameraRequest(self.camera.seq + 1, preset, element)
        return self.camera


_OPTIONS: weakref.WeakKeyDictionary[Session, ViewerOptions] = weakref.WeakKeyDictionary()
_OPTIONS_LOCK = threading.Lock()


def viewer_options(session: Session) -> ViewerOptions:
    """The view options of ``session`` (created with the defaults on first use)."""
    with _OPTIONS_LOCK:
        options = _OPTIONS.get(session)
        if options is None:
            options = _OPTIONS[session] = ViewerOptions()
        return options
