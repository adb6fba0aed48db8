"""The three levels of the manual's skills and the :class:`Supervisor` that runs them.

The levels (application, iTaSC, task FSMs), their lifecycle and the order of deployment are
described and built in :mod:`studio.skills.lifecycle`; the name checks are in
:mod:`studio.skills.names`, the :class:`Supervisor` in :mod:`studio.skills.supervisor`. This
module is the one import for all of them.
"""

from __future__ import annotations

from studio.skills.lifecycle import (
    LIFECYCLE,
    RESERVED_STATES,
    application_fsm,
    itasc_fsm,
    lifecycle_events,
    task_fsm,
)
from studio.skills.names import SkillNames, check_skills
from studio.skills.supervisor import EventRecord, Supervisor

__all__ = [
    "LIFECYCLE",
    "RESERVED_STATES",
    "EventRecord",
    "SkillNames",
    "Supervisor",
    "application_fsm",
    "check_skills",
    "itasc_fsm",
    "lifecycle_events",
    "task_fsm",
]
