"""The loop process's frame ring: a sender that falls behind drops live frames, never the
frames the run's recording keeps (the first of each recording period), and never the
newest one."""

from __future__ import annotations

import multiprocessing
import pickle
from pathlib import Path

from backend.loop_link import MAX_PENDING_FRAMES, ChildLink
from backend.record_period import recording_bucket
from backend.runner import Runner
from studio.project.build import build_application
from studio.project.io import load_project

TRACE_LINE = Path(__file__).resolve().parents[2] / "projects" / "trace_line"


def test_a_sender_behind_drops_live_frames_but_keeps_every_recorded_one() -> None:
    spec = load_project(TRACE_LINE)
    app = build_application(spec, TRACE_LINE)
    runner = Runner(app, spec)
    web_end, child_end = multiprocessing.Pipe(duplex=False)
    link = ChildLink(child_end, runner)
    runner.publish_listeners.append(link.frame_published)
    published: list[int] = []
    for _ in range(50):  # 50 frames of 4 ticks (the sender is not started: all wait)
        for _ in range(4):
            app.tick()
        runner.publish()
        published.append(app.steps)
    link.start()
    link.close()  # sends what waits, then stops
    received: list[int] = []
    while web_end.poll(1.0):
        message = pickle.loads(web_end.recv_bytes())
        if message[0] == "frame":
            received.append(message[1].snapshot.steps)
    rate = spec.rate_hz
    first_of_period = [steps for i, steps in enumerate(published)
                       if i == 0 or recording_bucket(steps, rate)
                       != recording_bucket(published[i - 1], rate)]
    assert received == sorted(received)
    assert set(first_of_period) <= set(received)  # the recording has no hole
    assert received[-1] == published[-1]  # the live view gets the newest frame
    # and the rest was dropped: no more than the ring's share of live frames got through
    assert len(received) <= len(first_of_period) + MAX_PENDING_FRAMES
    assert link.dropped_frames == len(published) - len(received) > 0
