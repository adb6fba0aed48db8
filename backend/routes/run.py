"""Health, run control and events: ``/api/health``, ``/api/run/*``, ``/api/events``."""

from __future__ import annotations

from dataclasses import asdict

from fastapi import APIRouter

import backend
from backend.errors import ERROR_RESPONSES
from backend.models import (
    ErrorInfoModel,
    EventModel,
    EventRequest,
    Health,
    RunStatus,
    SkillsStatus,
    StepRequest,
    TickStatisticsModel,
)
from backend.routes import SessionDep
from backend.session import Session
from backend.state import EventRecord

router = APIRouter(prefix="/api", responses=ERROR_RESPONSES)


def run_status(session: Session) -> RunStatus:
    """The run state from the latest published frame."""
    frame = session.frame
    stats = frame.stats
    return RunStatus(
        state=frame.state.value,
        time=frame.snapshot.time,
        steps=frame.snapshot.steps,
        rate_hz=frame.rate_hz,
        error=ErrorInfoModel(**asdict(frame.error)) if frame.error is not None else None,
        stats=TickStatisticsModel(
            ticks=stats.ticks,
            late_ticks=stats.late_ticks,
            late_fraction=stats.late_fraction,
            missed_fraction=stats.missed_fraction,
            worst_lateness_ms=stats.worst_lateness_s * 1e3,
            skipped_periods=stats.skipped_periods,
            tick_mean_us=stats.tick_time_mean_s * 1e6,
            tick_max_us=stats.tick_time_max_s * 1e6,
        ),
    )


def _event(record: EventRecord) -> EventModel:
    return EventModel(**asdict(record))


@router.get("/health", tags=["server"], summary="The server is up")
async def health(session: SessionDep) -> Health:
    """Always answers while the server runs, also when the session is in ``error``."""
    return Health(
        status="ok",
        version=backend.__version__,
        project=session.spec.name,
        state=session.frame.state.value,
    )


@router.get("/run", tags=["run"], summary="Run state and deadline statistics")
async def get_run(session: SessionDep) -> RunStatus:
    """State (idle, running, paused, error), simulated time, error and tick statistics."""
    return run_status(session)


@router.post("/run/start", tags=["run"], summary="Run in real time")
async def start(session: SessionDep) -> RunStatus:
    """Start (or resume) ticking at the project's rate in real time. 409 in ``error``."""
    await session.start_run()
    return run_status(session)


@router.post("/run/stop", tags=["run"], summary="Stop running")
async def stop(session: SessionDep) -> RunStatus:
    """Stop ticking; the robots stand still where they are."""
    await session.stop_run()
    return run_status(session)


@router.post("/run/pause", tags=["run"], summary="Pause a run")
async def pause(session: SessionDep) -> RunStatus:
    """Halt the run (``paused``); ``start`` resumes it."""
    await session.pause_run()
    return run_status(session)


@router.post("/run/step", tags=["run"], summary="Run single ticks")
async def step(session: SessionDep, body: StepRequest | None = None) -> RunStatus:
    """Run ``count`` ticks at once (default 1) and stay paused."""
    await session.step_run(body.count if body is not None else 1)
    return run_status(session)


@router.post("/run/reset", tags=["run"], summary="Reset the session")
async def reset(session: SessionDep) -> RunStatus:
    """Rebuild the application from the project (time 0, initial q); clears an error."""
    await session.reset()
    return run_status(session)


@router.get("/events", tags=["events"], summary="The event log")
async def list_events(session: SessionDep) -> list[EventModel]:
    """Events taken by the session, oldest first (the last 500)."""
    return [_event(record) for record in session.runner.event_log]


@router.post("/events", tags=["events"], status_code=202, summary="Send an event")
async def post_event(body: EventRequest, session: SessionDep) -> EventModel:
    """Send an event to the skills; it is logged and appears in the live stream."""
    return _event(await session.post_event(body.name))


@router.get("/skills", tags=["events"], summary="The project's skills")
async def get_skills(session: SessionDep) -> SkillsStatus:
    """Whether the project has skills, their active FSM states (from the latest frame)
    and the events their transitions wait for."""
    skills = session.runner.skills
    off = session.skills_off
    if off is not None:  # skill files with problems: the session runs without them
        return SkillsStatus(present=False, off=off.summary(), problems=off.messages)
    if skills is None:
        return SkillsStatus(present=False)
    events = sorted(getattr(skills, "known_events", ()))
    return SkillsStatus(
        present=True, active_states=list(session.frame.fsm_states), events=events
    )
