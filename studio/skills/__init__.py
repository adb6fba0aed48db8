"""Skills: the manual's three levels of FSMs (application, iTaSC, task), composite tasks,
events, monitors and a safe action vocabulary. See ``docs/skills.md``.

Typical use::

    from studio.skills import ApplicationContext, SkillNames, load_skills

    skills = load_skills(project_dir / "skills", names=SkillNames.from_application(app))
    supervisor = skills.supervisor(ApplicationContext(app))
    supervisor.configure()
    supervisor.start()
    while ...:
        app.tick()
        supervisor.step(app.time)
    supervisor.stop()
"""

from studio.skills.actions import (
    ACTION_KINDS,
    Action,
    Activate,
    Call,
    Deactivate,
    Send,
    SetGain,
    SetSetpoint,
    SetWeights,
    StartGenerator,
    StopGenerator,
)
from studio.skills.context import ApplicationContext, RecordingContext, SkillContext
from studio.skills.errors import Issue, SkillError, SkillFileError, SourcePos
from studio.skills.expressions import Condition, ExpressionError, parse_condition
from studio.skills.files import SkillSet, load_skills, read_skill_file
from studio.skills.fsm import DONE, EMERGENCY, State, StateMachine, Transition
from studio.skills.fsm_run import MachineRun
from studio.skills.levels import (
    LIFECYCLE,
    RESERVED_STATES,
    EventRecord,
    SkillNames,
    Supervisor,
    check_skills,
)
from studio.skills.monitors import Monitor, monitor
from studio.skills.run_state import TraceEntry

__all__ = [
    "ACTION_KINDS",
    "DONE",
    "EMERGENCY",
    "LIFECYCLE",
    "RESERVED_STATES",
    "Action",
    "Activate",
    "ApplicationContext",
    "Call",
    "Condition",
    "Deactivate",
    "EventRecord",
    "ExpressionError",
    "Issue",
    "MachineRun",
    "Monitor",
    "RecordingContext",
    "Send",
    "SetGain",
    "SetSetpoint",
    "SetWeights",
    "SkillContext",
    "SkillError",
    "SkillFileError",
    "SkillNames",
    "SkillSet",
    "SourcePos",
    "StartGenerator",
    "State",
    "StateMachine",
    "StopGenerator",
    "Supervisor",
    "TraceEntry",
    "Transition",
    "check_skills",
    "load_skills",
    "monitor",
    "parse_condition",
    "read_skill_file",
]
