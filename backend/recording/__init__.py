"""Record and replay: every run is recorded in the back end (bounded memory), a timeline
scrubs the 3D view, the plots and the active states, a recording exports and re-opens, and
breakpoints on FSM states and events pause the run.

* :mod:`~backend.recording.recorder` — :class:`Recorder` (one per session, fed by the
  runner's publications) and :func:`recorder_for`;
* :mod:`~backend.recording.format` — the file format of an exported recording.
"""

from backend.record_period import RECORD_PERIOD_S
from backend.recording.format import RECORDING_FORMAT, frame_from_dict, frame_to_dict
from backend.recording.recorder import (
    RECORDING_FRAMES,
    Breakpoints,
    Recorder,
    recorder_for,
)

__all__ = [
    "RECORDING_FORMAT", "RECORDING_FRAMES", "RECORD_PERIOD_S", "Breakpoints", "Recorder",
    "frame_from_dict", "frame_to_dict", "recorder_for",
]
