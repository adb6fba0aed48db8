"""Argument types shared by the ``itasc-studio`` sub-commands (``run``, ``bench``,
``sweep``): each turns one command-line word into a checked value or an
:class:`argparse.ArgumentTypeError` that says what was expected."""

from __future__ import annotations

import argparse
import math
import re


def positive_float(text: str) -> float:
    """A finite number > 0 (a duration [s], a rate [Hz])."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0 or value != value or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


_EVENT_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def event_argument(text: str) -> tuple[float, str]:
    """``T:NAME`` of ``run --event``: a time ≥ 0 [s] and an event name (``3.5:e_next``)."""
    time_text, colon, name = text.partition(":")
    if not colon:
        raise argparse.ArgumentTypeError(f"expected T:NAME (e.g. 3.5:e_next), got {text!r}")
    try:
        t = float(time_text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"the time of {text!r} is not a number (expected T:NAME, e.g. 3.5:e_next)"
        ) from None
    if not (math.isfinite(t) and t >= 0.0):
        raise argparse.ArgumentTypeError(f"the time of {text!r} must be ≥ 0 s")
    if not _EVENT_NAME.fullmatch(name):
        raise argparse.ArgumentTypeError(
            f"the event name of {text!r} must be a name like e_next (letters, digits, _)"
        )
    if name == "e_done":
        raise argparse.ArgumentTypeError("e_done is local to an FSM and cannot be sent")
    return t, name
