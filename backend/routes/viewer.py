"""The 3D view's display options and camera: ``GET, PUT /api/studio/viewer``,
``PUT /api/studio/viewer/selection``, ``POST /api/studio/viewer/camera``.

The options belong to the session (:func:`backend.viewer.viewer_options`); the viser mirror
reads them at its next update (within 1/30 s) and viser's own GUI checkbox follows, so the
browser studio and the 3D view's panel change the same setting.
"""

from __future__ import annotations

from typing import Literal, cast

from fastapi import APIRouter
from pydantic import BaseModel, ConfigDict, Field, StrictBool

from backend.errors import ERROR_RESPONSES
from backend.routes import SessionDep
from backend.viewer.options import viewer_options

router = APIRouter(prefix="/api/studio", tags=["viewer"], responses=ERROR_RESPONSES)

#: ``kind:name`` of a scene element
ELEMENT_PATTERN = r"^(robot|object|frame|vkc|cc):[^:]+$"


class ViewerSettings(BaseModel):
    """What the 3D view draws besides the scene."""

    model_config = ConfigDict(
        extra="forbid", json_schema_extra={"examples": [{"show_vkc_chains": True}]}
    )

    show_vkc_chains: StrictBool = Field(
        description="Draw each VKC's virtual joints as a chain of small axes from o1 to o2, "
        "labelled with the feature coordinates' names (teaching mode).",
        examples=[True],
    )


class ViewerSelection(BaseModel):
    """The element selected in the studio: the 3D view shows its gizmo (objects and
    object frames carried by objects), and only its."""

    model_config = ConfigDict(extra="forbid")

    element: str | None = Field(
        description="`kind:name` (robot, object, frame, vkc, cc), or null for none.",
        pattern=ELEMENT_PATTERN, examples=["frame:top_table"],
    )


class CameraMove(BaseModel):
    """Where the 3D view's camera should look (every connected view moves)."""

    model_config = ConfigDict(extra="forbid")

    preset: Literal["fit", "front", "side", "top", "iso"] = Field(
        "fit", description="The viewing direction; `fit` is the default oblique view."
    )
    element: str | None = Field(
        None, description="`kind:name` of the element to frame; null frames the whole scene.",
        pattern=ELEMENT_PATTERN, examples=["object:Table"],
    )


class CameraAnswer(CameraMove):
    seq: int = Field(description="The request's number (increases with every move).")


@router.get("/viewer", summary="The 3D view's display options")
async def get_viewer(session: SessionDep) -> ViewerSettings:
    """The options the viser mirror draws with now."""
    return ViewerSettings(show_vkc_chains=viewer_options(session).show_vkc_chains)


@router.put("/viewer", summary="Change the 3D view's display options")
async def put_viewer(settings: ViewerSettings, session: SessionDep) -> ViewerSettings:
    """Set the options; the mirror applies them at its next update (30 Hz)."""
    options = viewer_options(session)
    options.show_vkc_chains = settings.show_vkc_chains
    return ViewerSettings(show_vkc_chains=options.show_vkc_chains)


@router.put("/viewer/selection", summary="The element selected in the studio")
async def put_selection(selection: ViewerSelection, session: SessionDep) -> ViewerSelection:
    """Show the gizmo of the selected object or frame (none for other elements)."""
    viewer_options(session).selected = selection.element
    return selection


@router.post("/viewer/camera", summary="Move the 3D view's camera")
async def post_camera(move: CameraMove, session: SessionDep) -> CameraAnswer:
    """Frame the scene or one element from a preset direction (applied at the next
    update to every connected view)."""
    request = viewer_options(session).request_camera(move.preset, move.element)
    preset = cast(Literal["fit", "front", "side", "top", "iso"], request.preset)
    return CameraAnswer(preset=preset, element=request.element, seq=request.seq)
