"""The three levels of the manual's skills and the :class:`Supervisor` that runs them.

Levels (machines), in the order every event is delivered to them:

1. the **application FSM** (``application``): components outside iTaSC and iTaSC as a whole;
2. the **iTaSC FSM** (``itasc``): scene, robots, solver; its ``Running`` state holds the
   composite-task FSM (the user's behaviour, ``skills/composite_task.yaml``) as sub-states;
3. one **task FSM** per task (named after the task file): its ``Running`` state holds the
   task's running FSM (``skills/tasks/<task>.yaml``) as sub-states.

Each level has the lifecycle ``Idle → Configuring → Configured → Starting → Started →
Running → Stopping → Stopped`` and an ``Emergency`` state that ``e_emergency`` (a priority
event) reaches from anywhere. The deployment order follows from lifecycle events only::

    configure(): e_configure → application Configuring → e_configureITaSC
                 → itasc Configuring → e_configureTasks → each task Configuring → (e_done)
                 → task Configured → e_<task>Configured … → itasc Configured (when_all)
                 → e_ITaSCConfigured → application Configured
    start():     e_start → … → e_startTasks → tasks Started → e_<task>Started …
                 → itasc Started → e_ITaSCStarted → application Started → (e_done)
                 → application Running → e_runITaSC → itasc Running → e_runTasks
                 → tasks Running; the composite-task FSM's initial state is entered.
    stop():      e_stop → … → e_stopTasks → tasks Stopping → (e_done) → Stopped
                 → e_<task>Stopped … → itasc Stopped → e_ITaSCStopped → application Stopped

Every lifecycle state's entry calls ``context.lifecycle(level, machine, state)`` first.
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
