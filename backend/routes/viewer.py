"""The 3D view's display options: ``GET, PUT /api/studio/viewer``.

The options belong to the session (:func:`backend.viewer.viewer_options`); the viser mirror
reads them at its next update (within 1/30 s) and viser's own GUI checkbox follows, so the
browser studio and the 3D view's panel change the same setting.
"""

from __future__ import annotations

from fastapi import APIRouter
from pydantic import BaseModel, ConfigDict, Field, StrictBool

from backend.errors import ERROR_RESPONSES
from backend.routes import SessionDep
from backend.viewer import viewer_options

router = APIRouter(prefix="/api/studio", tags=["viewer"], responses=ERROR_RESPONSES)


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
