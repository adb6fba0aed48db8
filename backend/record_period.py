"""The recording's period: which published frames the run's recording keeps.

One rule for two places: the recorder (:mod:`backend.recording.recorder`) keeps the first
frame of each period, and the loop process (:mod:`backend.loop_process`) never drops such
a frame when its sender falls behind.
"""

from __future__ import annotations

__all__ = ["RECORD_PERIOD_S", "recording_bucket"]

#: Simulated time [s] between two recorded frames (a whole number of ticks at 500 Hz).
RECORD_PERIOD_S = 0.04


def recording_bucket(steps: int, rate_hz: float) -> int:
    """The recording period that a frame taken after ``steps`` ticks at ``rate_hz`` [Hz]
    falls in (periods of :data:`RECORD_PERIOD_S`, a whole number of ticks each)."""
    return steps // max(1, round(rate_hz * RECORD_PERIOD_S))
