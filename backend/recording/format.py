"""An exported recording: JSON, ``{"format": "itasc-recording", "version": 1, "project",
"rate_hz", "frames": [...], "events": [...]}``; each frame holds what the replay shows
(time, ticks, run state, active FSM states, q, every CC's outputs, the link, frame and
desired poses, beams and traced points; poses as 16 row-major numbers)."""

from __future__ import annotations

from typing import Any

import numpy as np

from backend.state import EventRecord, LiveFrame, RunState, TickStatistics
from studio.snapshot import EngineSnapshot, TaskSnapshot

RECORDING_FORMAT = "itasc-recording"
RECORDING_VERSION = 1


def _poses(poses: dict[str, Any]) -> dict[str, list[float]]:
    return {name: np.asarray(T, dtype=float).reshape(-1).tolist() for name, T in poses.items()}


def _matrices(data: dict[str, list[float]]) -> dict[str, Any]:
    return {name: np.asarray(v, dtype=float).reshape(4, 4) for name, v in data.items()}


def _vectors(data: dict[str, Any]) -> dict[str, list[float]]:
    return {name: np.asarray(v, dtype=float).tolist() for name, v in data.items()}


def _arrays(data: dict[str, list[float]]) -> dict[str, Any]:
    return {name: np.asarray(v, dtype=float) for name, v in data.items()}


def task_to_dict(task: TaskSnapshot) -> dict[str, Any]:
    """One CC's outputs as plain numbers."""
    return {
        "name": task.name, "priority": task.priority, "outputs": list(task.outputs),
        "y": task.y.tolist(), "yd": task.yd.tolist(), "error": task.error.tolist(),
        "weight": np.asarray(task.weight, dtype=float).tolist(), "kp": task.kp.tolist(),
        "active": bool(task.active), "units": list(task.units),
    }


def frame_to_dict(frame: LiveFrame) -> dict[str, Any]:
    """A recorded frame as JSON-ready data."""
    s = frame.snapshot
    return {
        "t": s.time, "steps": s.steps, "state": str(frame.state),
        "fsm": list(frame.fsm_states), "q": s.q.tolist(), "qdot": s.qdot.tolist(),
        "tasks": [task_to_dict(t) for t in s.tasks],
        "features": _vectors(s.features),
        "frame_poses": _poses(s.frame_poses),
        "link_poses": {robot: _poses(links) for robot, links in s.link_poses.items()},
        "desired_o1_poses": _poses(s.desired_o1_poses),
        "laser_beams": {n: [np.asarray(a).tolist(), np.asarray(b).tolist()]
                        for n, (a, b) in s.laser_beams.items()},
        "traced_points": _vectors(s.traced_points),
        "desired_points": _vectors(s.desired_points),
    }


def frame_from_dict(data: dict[str, Any], rate_hz: float) -> LiveFrame:
    """A recorded frame read back (what a replay needs; no uncertainty ghosts or chains).

    Raises:
        KeyError, TypeError, ValueError: not a recorded frame.
    """
    tasks = tuple(
        TaskSnapshot(
            str(t["name"]), int(t["priority"]), tuple(str(o) for o in t["outputs"]),
            np.asarray(t["y"], dtype=float), np.asarray(t["yd"], dtype=float),
            np.asarray(t["error"], dtype=float), np.asarray(t["weight"], dtype=float),
            np.asarray(t["kp"], dtype=float), bool(t["active"]),
            tuple(str(u) for u in t.get("units", ())),
        )
        for t in data["tasks"]
    )
    snapshot = EngineSnapshot(
        time=float(data["t"]), steps=int(data["steps"]),
        q=np.asarray(data["q"], dtype=float), qdot=np.asarray(data["qdot"], dtype=float),
        tasks=tasks, features=_arrays(data["features"]),
        frame_poses=_matrices(data["frame_poses"]),
        link_poses={robot: _matrices(links) for robot, links in data["link_poses"].items()},
        desired_o1_poses=_matrices(data["desired_o1_poses"]),
        laser_beams={n: (np.asarray(a, dtype=float), np.asarray(b, dtype=float))
                     for n, (a, b) in data["laser_beams"].items()},
        traced_points=_arrays(data["traced_points"]),
        desired_points=_arrays(data["desired_points"]),
    )
    return LiveFrame(
        seq=0, wall_time=0.0, state=RunState(data["state"]), error=None, rate_hz=rate_hz,
        stats=TickStatistics(), snapshot=snapshot, events=(),
        fsm_states=tuple(str(s) for s in data["fsm"]), scene_version=0,
    )


def event_to_dict(event: EventRecord) -> dict[str, Any]:
    return {"seq": event.seq, "name": event.name, "t": event.time, "tick": event.tick,
            "source": event.source}


def event_from_dict(data: dict[str, Any]) -> EventRecord:
    return EventRecord(int(data["seq"]), str(data["name"]), float(data["t"]), int(data["tick"]),
                       0.0, str(data.get("source", "api")))
