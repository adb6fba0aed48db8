"""Record and replay: ``/api/replay`` (see :mod:`backend.recording`).

``GET /api/replay`` the recording's extent and the replay's state; ``PUT /api/replay/cursor``
shows the recording at ``t`` in the 3D view (``DELETE``: back to live);
``GET /api/replay/sample?t=`` what it shows there (active states, every CC's outputs);
``GET /api/replay/series?task=`` a CC's recorded y and yd; ``GET /api/replay/export`` the
recording as JSON, ``POST /api/replay/import`` re-opens one (``DELETE``: back to the live
recording; the request body limit applies, so a long recording is saved and opened in the
project folder instead: ``POST /api/replay/save``, ``POST /api/replay/open``, gzipped JSON
under ``recordings/``); ``PUT /api/replay/breakpoints`` FSM states and events that pause
the run.
"""

from __future__ import annotations

import gzip
import json
import re
from typing import Annotated, Any

from fastapi import APIRouter, Body, Query
from fastapi.responses import JSONResponse
from pydantic import BaseModel, ConfigDict, Field

from backend.commands import CommandError
from backend.errors import ERROR_RESPONSES
from backend.recording import Breakpoints, recorder_for
from backend.routes import SessionDep
from backend.session import Session, confined_path
from studio.project.bounds import FEW, bounded_data
from studio.project.limits import DataLimitError, gunzip_limited, load_json_data

#: where saved recordings go, in the project folder
RECORDINGS_DIR = "recordings"
RECORDING_NAME = r"^[A-Za-z0-9_.-]{1,80}$"
#: Largest recording opened from the project folder, unpacked [bytes] (a full recording of
#: a one-robot project is a few tens of MB; a gzip bomb is refused as it unpacks).
MAX_RECORDING_BYTES = 128 << 20

router = APIRouter(prefix="/api/replay", tags=["replay"], responses=ERROR_RESPONSES)


def record(session: Session) -> None:
    """Start recording ``session``'s runs (idempotent)."""
    recorder_for(session)


class Cursor(BaseModel):
    """Where the timeline is."""

    model_config = ConfigDict(extra="forbid")
    t: float = Field(description="Simulated time [s] to show.", examples=[5.0])


class RecordingFile(BaseModel):
    """A recording saved in the project's ``recordings/`` folder."""

    model_config = ConfigDict(extra="forbid")
    name: str = Field(description="File name without folder (``.json.gz`` is added).",
                      pattern=RECORDING_NAME, examples=["first-run"])


def _recording_path(session: Session, name: str) -> Any:
    stem = re.sub(r"\.json(\.gz)?$", "", name)
    return confined_path(session.project_dir, f"{RECORDINGS_DIR}/{stem}.json.gz")


class BreakpointSet(BaseModel):
    """What pauses a run: an FSM state entered, an event taken."""

    model_config = ConfigDict(extra="forbid")
    states: Annotated[list[str], FEW] = Field(default_factory=list, examples=[["TraceCircle"]])
    events: Annotated[list[str], FEW] = Field(default_factory=list, examples=[["e_done"]])


@router.get("", summary="The recording and the replay's state")
async def get_replay(session: SessionDep) -> dict[str, Any]:
    """Frames recorded (and the cap), their time span, cursor, breakpoints, last hit."""
    return recorder_for(session).summary()


@router.put("/cursor", summary="Show the recording at t")
async def put_cursor(cursor: Cursor, session: SessionDep) -> dict[str, Any]:
    """The 3D view shows the recorded frame at ``t`` (the last at or before it)."""
    recorder = recorder_for(session)
    if recorder.scrub(cursor.t) is None:
        recorder.scrub(None)
        raise CommandError("nothing is recorded yet: start a run", code="conflict")
    sample = recorder.sample(cursor.t)
    assert sample is not None
    return sample


@router.delete("/cursor", summary="Back to the live view")
async def delete_cursor(session: SessionDep) -> dict[str, Any]:
    recorder = recorder_for(session)
    recorder.scrub(None)
    return recorder.summary()


@router.get("/sample", summary="What the recording shows at t")
async def get_sample(session: SessionDep, t: float = Query(description="[s]")) -> dict[str, Any]:
    sample = recorder_for(session).sample(t)
    if sample is None:
        raise CommandError("nothing is recorded yet: start a run", code="not_found")
    return sample


@router.get("/series", summary="A CC's recorded y and yd")
async def get_series(
    session: SessionDep,
    task: str = Query(description="The CC's name."),
    every: int = Query(1, ge=1, le=1000, description="Every n-th recorded frame."),
) -> dict[str, Any]:
    return recorder_for(session).series(task, every)


@router.get("/export", summary="The recording as a JSON file")
async def export_recording(session: SessionDep) -> JSONResponse:
    document = recorder_for(session).export()
    name = (document["project"] or "recording").replace('"', "")
    return JSONResponse(document, headers={
        "Content-Disposition": f'attachment; filename="{name}-recording.json"'})


@router.post("/import", summary="Re-open an exported recording")
async def import_recording(
    session: SessionDep,
    document: Annotated[dict[str, Any], Body(description="An exported recording.")],
) -> dict[str, Any]:
    recorder = recorder_for(session)
    try:
        recorder.open(bounded_data(document))  # numbers finite: JSON bodies may say NaN
    except ValueError as error:
        raise CommandError(str(error), path="body") from error
    return recorder.summary()


@router.delete("/import", summary="Back to the live recording")
async def close_import(session: SessionDep) -> dict[str, Any]:
    recorder = recorder_for(session)
    recorder.close_imported()
    return recorder.summary()


@router.post("/save", summary="Save the recording in the project folder")
async def save_recording(file: RecordingFile, session: SessionDep) -> dict[str, Any]:
    path = _recording_path(session, file.name)
    path.parent.mkdir(parents=True, exist_ok=True)
    document = recorder_for(session).export()
    path.write_bytes(gzip.compress(json.dumps(document).encode("utf-8"), compresslevel=5))
    return {"path": path.relative_to(session.project_dir.resolve()).as_posix(),
            "frames": len(document["frames"])}


@router.post("/open", summary="Re-open a recording saved in the project folder")
async def open_recording(file: RecordingFile, session: SessionDep) -> dict[str, Any]:
    path = _recording_path(session, file.name)
    if not path.is_file():
        raise CommandError(f"no recording {file.name!r} in {RECORDINGS_DIR}/",
                           code="not_found", path="name")
    recorder = recorder_for(session)
    where = f"{RECORDINGS_DIR}/{path.name}"
    try:
        text = gunzip_limited(path.read_bytes(), where, MAX_RECORDING_BYTES)
        recorder.open(load_json_data(text, where, MAX_RECORDING_BYTES))
    except (DataLimitError, ValueError, OSError) as error:
        raise CommandError(str(error), path="name") from error
    return recorder.summary()


@router.put("/breakpoints", summary="FSM states and events that pause the run")
async def put_breakpoints(points: BreakpointSet, session: SessionDep) -> dict[str, Any]:
    recorder = recorder_for(session)
    recorder.breakpoints = Breakpoints(frozenset(points.states), frozenset(points.events))
    return recorder.summary()
