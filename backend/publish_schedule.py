"""When the runner publishes a live frame while running: on a grid of about
:data:`PUBLISH_HZ`, on each recording period's first tick, and never where the
publication would make the next tick late (unless the recording keeps that frame)."""

from __future__ import annotations

from collections.abc import Callable

from backend.record_period import recording_bucket

__all__ = ["PUBLISH_HZ", "PublishSchedule"]

#: Frames are published at about this rate [Hz] (the stream's maximum is 120 Hz).
PUBLISH_HZ = 125.0


class PublishSchedule:
    """Which ticks of a run publish a frame.

    Publications fall due every :attr:`every` ticks (on multiples of it, so that they
    stay on a grid) and on the first tick of each recording period
    (:func:`~backend.record_period.recording_bucket`). A due publication that would push
    the next tick past its slot (the time left is shorter than the mean publication: the
    tick ran long) waits for a tick that leaves the time, except on a recording period's
    first tick, which is always published (the run's recording keeps that frame).
    """

    def __init__(self) -> None:
        #: ticks between two publications of the grid (:meth:`set_rate`)
        self.every = 1
        #: a publication fell due and waits for a tick that leaves time for it
        self.postponed = False

    def set_rate(self, rate_hz: float) -> None:
        """Put the grid at about :data:`PUBLISH_HZ` for an application ticking at
        ``rate_hz`` [Hz]."""
        self.every = max(1, round(rate_hz / PUBLISH_HZ))

    def publish_now(self, steps: int, rate: float, time_left: Callable[[], float],
                    publish_mean_s: float) -> bool:
        """After the tick that made ``steps`` ticks at ``rate`` [Hz]: whether to publish
        now, given the time [s] left before the next slot's wake-up (``time_left()``) and
        a publication's mean cost ``publish_mean_s`` [s]. A due publication that does not
        fit stays due (:attr:`postponed`)."""
        first_of_period = recording_bucket(steps, rate) != recording_bucket(steps - 1, rate)
        due = self.postponed or steps % self.every == 0 or first_of_period
        if not due:
            return False
        if first_of_period or time_left() >= publish_mean_s:
            self.postponed = False
            return True
        self.postponed = True
        return False
