"""The loop process's frame ring: a sender that falls behind drops live frames, never the
frames the run's recording keeps (the first of each recording period), and never the
newest one; the control thread encodes the frames in its idle time, the sender thread
those that found none."""

from __future__ import annotations

import multiprocessing
import pickle
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from backend_helpers import wait_for

from backend import loop_link
from backend.frame_wire import FrameEncoding, decode_frame
from backend.loop_link import MAX_PENDING_FRAMES, MAX_QUEUED_FRAMES, ChildLink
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
            received.append(decode_frame(message).snapshot.steps)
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


class _Reader:
    """The web side of the pipe, read in a thread of its own (the steps of each frame)."""

    def __init__(self, conn: Any) -> None:
        self.conn = conn
        self.steps: list[int] = []
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        try:
            while True:
                message = pickle.loads(self.conn.recv_bytes())
                if message[0] == "frame":
                    self.steps.append(decode_frame(message).snapshot.steps)
        except (EOFError, OSError):
            return

    def join(self) -> None:
        self._thread.join(10.0)


def _linked_runner(tick_s: float) -> tuple[Runner, ChildLink, _Reader, list[int],
                                          list[int]]:
    """A runner on a fake clock (each tick takes ``tick_s`` of it) with a child link as
    the loop process wires it; the threads that encoded frames, the frames published."""
    spec = load_project(TRACE_LINE)
    now = [100.0]

    def sleep(seconds: float) -> None:
        now[0] += seconds
        time.sleep(0)

    runner = Runner(build_application(spec, TRACE_LINE), spec, clock=lambda: now[0],
                    sleep=sleep)
    original = runner._tick

    def tick() -> bool:
        now[0] += tick_s
        return original()

    runner._tick = tick  # type: ignore[method-assign]
    web_end, child_end = multiprocessing.Pipe(duplex=False)
    link = ChildLink(child_end, runner)
    runner.publish_listeners.append(link.frame_published)
    runner.idle_work.append(link)
    published: list[int] = []
    runner.publish_listeners.append(lambda frame: published.append(frame.snapshot.steps))
    encoders: list[int] = []
    return runner, link, _Reader(web_end), encoders, published


def _run_linked(runner: Runner, link: ChildLink, ticks: int, encoders: list[int],
                monkeypatch: pytest.MonkeyPatch) -> int | None:
    """Run ``ticks`` ticks, stop, send what waits; the runner thread's kernel id."""
    original = FrameEncoding.step

    def step(encoding: FrameEncoding) -> bytes | None:
        encoders.append(threading.get_native_id())
        return original(encoding)

    monkeypatch.setattr(FrameEncoding, "step", step)
    link.start()
    runner.start_thread()
    thread_id = runner.native_thread_id
    try:
        runner.commands.submit("start", Runner.start).result(20.0)
        wait_for(lambda: runner.stats.ticks >= ticks)
        runner.commands.submit("stop", Runner.stop).result(20.0)
        wait_for(lambda: link.waiting_frames == 0)
    finally:
        runner.shutdown()
        link.close()
    return thread_id


def _first_of_each_period(published: list[int], rate: float) -> set[int]:
    return {steps for i, steps in enumerate(published)
            if i == 0 or recording_bucket(steps, rate) != recording_bucket(published[i - 1], rate)}


def test_the_control_thread_encodes_its_frames_in_its_idle_time(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Ticks that leave time: every frame is encoded by the control thread itself (no
    other thread of the loop process holds the GIL for it), and they arrive in order, the
    recording's and the newest among them. (No frame is ever overdue here: a loaded
    machine must not make the sender take one.)"""
    monkeypatch.setattr(loop_link, "IDLE_WAIT_LIMIT_S", 3600.0)
    runner, link, reader, encoders, published = _linked_runner(tick_s=0.0002)
    control_thread = _run_linked(runner, link, 200, encoders, monkeypatch)
    reader.join()
    assert set(encoders) == {control_thread} and link.encoded_by_sender == 0
    assert reader.steps == sorted(reader.steps)
    assert _first_of_each_period(published, runner.app.rate_hz) <= set(reader.steps)
    assert reader.steps[-1] == published[-1]
    assert len(reader.steps) + link.dropped_frames == len(published)


def test_frames_that_find_no_idle_time_are_sent_by_the_sender_with_the_recording_whole(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Ticks that fill their period: the frames wait, the sender thread encodes the
    overdue ones; the recording's frames and the newest frame all arrive, in order."""
    spec = load_project(TRACE_LINE)
    runner, link, reader, encoders, published = _linked_runner(tick_s=1.0 / spec.rate_hz)
    _run_linked(runner, link, 100, encoders, monkeypatch)
    reader.join()
    assert link.encoded_by_sender > 0
    assert reader.steps == sorted(reader.steps)
    assert _first_of_each_period(published, spec.rate_hz) <= set(reader.steps)
    assert reader.steps[-1] == published[-1]


def test_a_frame_encoded_in_pieces_decodes_to_the_same_frame() -> None:
    """Each CC and each robot's link poses are a piece, then the envelope; the decoded
    frame equals the published one (a 3D view's link poses and the plots' CC values)."""
    spec = load_project(TRACE_LINE)
    runner = Runner(build_application(spec, TRACE_LINE), spec)
    runner.draw_chains = True
    for _ in range(5):
        runner.app.tick()
    runner.publish()
    frame = runner.latest
    assert frame is not None
    snapshot = frame.snapshot
    assert snapshot.tasks and snapshot.link_poses
    encoding = FrameEncoding(frame)
    steps = 1
    while (message := encoding.step()) is None:
        steps += 1
    assert steps == len(snapshot.tasks) + len(snapshot.link_poses) + 1
    decoded = decode_frame(pickle.loads(message))
    assert (decoded.seq, decoded.state, decoded.stats, decoded.events) == (
        frame.seq, frame.state, frame.stats, frame.events)
    got = decoded.snapshot
    assert [t.name for t in got.tasks] == [t.name for t in snapshot.tasks]
    for mine, theirs in zip(got.tasks, snapshot.tasks, strict=True):
        for name in ("y", "yd", "error", "weight", "kp"):
            assert np.array_equal(getattr(mine, name), getattr(theirs, name))
        assert (mine.active, mine.units, mine.outputs) == (
            theirs.active, theirs.units, theirs.outputs)
    assert list(got.link_poses) == list(snapshot.link_poses)
    for robot, links in snapshot.link_poses.items():
        assert list(got.link_poses[robot]) == list(links)
        assert all(np.array_equal(got.link_poses[robot][k], v) for k, v in links.items())
    assert np.array_equal(got.q, snapshot.q) and got.steps == snapshot.steps
    assert got.chain_joint_poses.keys() == snapshot.chain_joint_poses.keys()


def test_the_control_thread_encodes_ahead_of_a_busy_sender_but_only_so_far(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Up to ``MAX_QUEUED_FRAMES`` encoded frames may wait for the sender (one it is busy
    with, an overdue frame it encodes, does not stop the control thread); beyond, frames
    stay in the ring, whose rules drop the oldest live ones. (No frame falls overdue
    here, however loaded the machine.)"""
    monkeypatch.setattr(loop_link, "IDLE_WAIT_LIMIT_S", 3600.0)
    spec = load_project(TRACE_LINE)
    runner = Runner(build_application(spec, TRACE_LINE), spec)
    web_end, child_end = multiprocessing.Pipe(duplex=False)
    link = ChildLink(child_end, runner)
    runner.publish_listeners.append(link.frame_published)
    for _ in range(MAX_QUEUED_FRAMES + 1):
        runner.app.tick()
        runner.publish()
    link.do_idle_work(lambda: float("inf"))  # the sender is not running: nothing written
    assert link.waiting_frames == 1
    reader = _Reader(web_end)
    link.start()
    wait_for(lambda: len(reader.steps) == MAX_QUEUED_FRAMES)
    link.do_idle_work(lambda: float("inf"))
    wait_for(lambda: len(reader.steps) == MAX_QUEUED_FRAMES + 1)
    assert link.waiting_frames == 0 and link.encoded_by_sender == 0
    link.close()
    assert reader.steps == sorted(reader.steps)


class _PublishingAt:
    """A runner that is not started, on a fake clock, with a child link whose sender is not
    started yet: frames are published by hand at chosen times (the link measures their
    wait on the runner's clock)."""

    def __init__(self) -> None:
        spec = load_project(TRACE_LINE)
        self.now = 0.0
        self.runner = Runner(build_application(spec, TRACE_LINE), spec,
                             clock=lambda: self.now)
        self.web_end, child_end = multiprocessing.Pipe(duplex=False)
        self.link = ChildLink(child_end, self.runner)
        self.runner.publish_listeners.append(self.link.frame_published)
        self.published: list[int] = []

    def publish(self, at_s: float, ticks: int) -> int:
        """Tick ``ticks`` times, then publish at ``at_s`` [s]; the frame's steps."""
        for _ in range(ticks):
            self.runner.app.tick()
        self.now = at_s
        self.runner.publish()
        self.published.append(self.runner.app.steps)
        return self.runner.app.steps


def _encoded_steps(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """The steps of the frame behind every piece encoded from now on (any thread)."""
    encoded: list[int] = []
    original = FrameEncoding.step

    def step(encoding: FrameEncoding) -> bytes | None:
        encoded.append(encoding.frame.snapshot.steps)
        return original(encoding)

    monkeypatch.setattr(FrameEncoding, "step", step)
    return encoded


def test_an_overdue_live_frame_is_dropped_unencoded_while_the_recording_s_and_the_newest_are_sent(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Ticks that leave no time (``time_left`` 0): a live frame that waited
    ``IDLE_WAIT_LIMIT_S`` with a newer one behind it is dropped (counted among the
    stream's drops) and never encoded, not a piece of it; the recording period's first
    frame and the newest frame wait however long, and the sender thread sends them."""
    limit = loop_link.IDLE_WAIT_LIMIT_S
    rig = _PublishingAt()
    period_ticks = round(rig.runner.app.rate_hz * 0.04)
    recorded = rig.publish(0.0, period_ticks)  # the first frame of a recording period
    stale = rig.publish(0.2 * limit, 2)
    younger = rig.publish(0.4 * limit, 2)
    newest = rig.publish(1.1 * limit, 2)
    assert recording_bucket(newest, rig.runner.app.rate_hz) == recording_bucket(
        recorded, rig.runner.app.rate_hz)  # one recorded frame, three live ones
    assert rig.link.waiting_frames == 4 and rig.link.dropped_frames == 0
    encoded = _encoded_steps(monkeypatch)
    rig.now = 1.3 * limit  # ``stale`` waited 1.1 limits, ``younger`` 0.9
    rig.link.do_idle_work(lambda: 0.0)
    assert (rig.link.dropped_overdue, rig.link.dropped_frames) == (1, 1)
    assert rig.link.waiting_frames == 3 and not encoded
    rig.now = 3.0 * limit  # every frame overdue now: only the newest live one stays
    rig.link.do_idle_work(lambda: 0.0)
    assert (rig.link.dropped_overdue, rig.link.dropped_frames) == (2, 2)
    assert rig.link.waiting_frames == 2 and not encoded
    reader = _Reader(rig.web_end)
    rig.link.start()  # the sender takes the overdue frames over (asked by the first call)
    wait_for(lambda: len(reader.steps) == 2)
    rig.link.close()
    assert reader.steps == [recorded, newest]
    assert stale not in encoded and younger not in encoded
    assert set(encoded) == {recorded, newest} and rig.link.encoded_by_sender == 2


def test_recording_frames_are_never_dropped_for_waiting_and_arrive_in_order(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Twelve recording periods published while the ticks leave no time, each first
    frame followed by live ones, all of them overdue by the end (the ring's limit drops
    live frames too): every recording frame reaches the web side, in order, and the
    newest frame last; what is dropped is live, and not a piece of it was encoded."""
    limit = loop_link.IDLE_WAIT_LIMIT_S
    rig = _PublishingAt()
    rate = rig.runner.app.rate_hz
    period_ticks = round(rate * 0.04)
    at = 0.0
    for period in range(1, 13):  # the period's first frame, then two live ones
        for ticks in (period * period_ticks - rig.runner.app.steps, 4, 4):
            rig.publish(at, ticks)
            at += 0.3 * limit
            rig.link.do_idle_work(lambda: 0.0)
    firsts = _first_of_each_period(rig.published, rate)
    assert len(firsts) == 12
    encoded = _encoded_steps(monkeypatch)
    rig.now = at + 2.0 * limit
    rig.link.do_idle_work(lambda: 0.0)
    assert rig.link.dropped_frames > 0 and not encoded  # live frames: ring and overdue
    reader = _Reader(rig.web_end)
    rig.link.start()
    wait_for(lambda: len(reader.steps) == len(firsts) + 1)
    rig.link.close()
    reader.join()
    assert reader.steps == [*sorted(firsts), rig.published[-1]]
    assert set(encoded) == set(reader.steps)  # no piece of a dropped frame was encoded
    assert rig.link.dropped_frames == len(rig.published) - len(reader.steps)
