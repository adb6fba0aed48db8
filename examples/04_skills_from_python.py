"""04 — Skills driven from Python: FSMs, events and a monitor.

What it teaches
    In iTaSC a *skill* switches tasks on and off and starts their trajectories. It is
    written as finite-state machines (FSMs): a *composite task* FSM that sequences the
    work, and one FSM per task that acts on its constraint-controller. They react to
    *events*: sent by the user (here: from Python), by each other, or by *monitors* that
    watch a condition such as ``error(CC_TraceLine) < 0.0005 for 0.2 s``.

    ``Supervisor`` runs them together with the application's lifecycle
    (configure → start → run); ``ProjectSkills`` ticks both: ``app.tick()`` while the
    iTaSC FSM is Running, then one supervisor step. ``post_event("e_go")`` queues an event
    for the next tick. The same FSMs can be written as YAML files (docs/skills.md,
    projects/laser_tracing/skills/).

The scene is the manual's trace_line, but its CC starts switched off. The composite FSM
waits in ``Waiting`` until the user sends ``e_go``, then ``Tracing`` sends ``e_trace`` to
the task FSM, which starts the line generator and fades the CC in over 0.2 s; ``e_pause``
from the user stops the generator (the tool holds where it is). A monitor raises
``e_onTrack`` once the tool has followed the line within 0.5 mm for 0.2 s, and a ``Call``
action (Python only) notes the time of every switch.

It prints the state changes and events with their times, and where the tool was:
still before ``e_go``, moving while tracing, still again after ``e_pause``.

Run:  python examples/04_skills_from_python.py [--duration 3]
"""

from __future__ import annotations

import argparse
import math

from studio.application import Application
from studio.skills import (
    RESERVED_STATES,
    Activate,
    ApplicationContext,
    Call,
    Send,
    SkillNames,
    StartGenerator,
    StateMachine,
    StopGenerator,
    Supervisor,
)
from studio.skills.project import ProjectSkills
from studio.spatial import pose_from_xyz_rpy
from studio.tasks.trajectories import Line


def build() -> Application:
    app = Application(rate_hz=500)
    app.add_robot("Robot", "panda",
                  q=[-0.08197, -0.39602, -0.25369, -2.41234, -0.10797, 2.02545, 0.51619])
    app.add_object("Table", "table", T_world_base=pose_from_xyz_rpy((0.4, 0.0, 0.0)),
                   parameters={"size": [0.6, 0.8], "height": 0.3})
    app.add_object_frame("endEffector_robot", "panda_hand_tcp", "Robot")
    app.add_object_frame("top_table", "top", "Table")
    app.add_virtual_kinematic_chain("VKC_TraceLine", "endEffector_robot", "top_table")
    line = Line([0, -0.15, 0.05, math.pi, 0, 0], [0, 0.15, 0.05, math.pi, 0, 0], speed=0.1)
    app.add_constraint_controller("CC_TraceLine", "endEffector_robot", "top_table",
                                  "VKC_TraceLine", 1, kp=10.0, active=False, trajectory=line)
    app.add_solver("Solver", "wdls")
    app.configure()
    return app


def skills(app: Application, switches: list[float]) -> Supervisor:
    """The composite-task FSM and the task FSM of CC_TraceLine, built in Python."""
    note = Call(fn=lambda context: switches.append(context.time()))
    composite = StateMachine("trace_demo")
    composite.external("e_go", "e_pause")              # events the user may send
    composite.state("Waiting").on("e_go", "Tracing")
    composite.state("Tracing", entry=[Send("e_trace"), note]).on("e_pause", "Paused")
    composite.state("Paused", entry=[Send("e_hold"), note])
    composite.monitor("on_track", "error(CC_TraceLine) < 0.0005 for 0.2 s", "e_onTrack",
                      state="Tracing")

    task = StateMachine("TraceLine", task="CC_TraceLine")  # actions act on this CC
    task.state("Off").on("e_trace", "Tracing")
    task.state("Tracing", entry=[StartGenerator(), Activate(ramp=0.2)]).on("e_hold", "Holding")
    task.state("Holding", entry=[StopGenerator()])
    return Supervisor(ApplicationContext(app), composite, [task],
                      names=SkillNames.from_application(app))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=3.0, help="simulated time [s]")
    duration = parser.parse_args().duration
    app = build()
    switches: list[float] = []
    session = ProjectSkills(app, skills(app, switches))
    session.start()  # configure and start every level through its lifecycle FSM

    # the user's events: e_go at 20 % of the run, e_pause at 70 %, as tick numbers; an
    # event posted before a tick is handled by the supervisor step at the end of that tick
    steps = round(duration * app.rate_hz)
    user_events = {round(0.2 * steps): "e_go", round(0.7 * steps): "e_pause"}
    tool = app.scene.frame("endEffector_robot")
    tool_y = [float(tool.T_world_frame.translation[1])]  # world y of the tool, every tick
    for step in range(1, steps + 1):
        if step in user_events:
            session.post_event(user_events[step])
        session.tick()
        tool_y.append(float(tool.T_world_frame.translation[1]))

    print("state changes (the lifecycle states left out):")
    for entry in session.supervisor.trace:
        if entry.target not in RESERVED_STATES:
            print(f"  t = {entry.time:5.3f} s  {entry.machine:<9} on {entry.trigger:<8} "
                  f"-> {entry.target}")
    # an event is logged when it is raised: the user's events at the time of the step before
    # the one that handles them (posted between two ticks)
    print("events (the lifecycle events left out):")
    for record in session.supervisor.events:
        if record.name in ("e_go", "e_pause", "e_trace", "e_hold", "e_onTrack"):
            print(f"  t = {record.time:5.3f} s  {record.name:<9} from {record.source}")
    print(f"Call action ran at: {', '.join(f'{t:.3f}' for t in switches)} s")
    go, pause = sorted(user_events)
    print(f"tool moved before e_go: {abs(tool_y[go] - tool_y[0]):.6f} m")
    print(f"tool moved while tracing: {abs(tool_y[pause] - tool_y[go]):.6f} m")
    print(f"tool moved after e_pause: {abs(tool_y[-1] - tool_y[pause]):.6f} m")
    print(f"tool speed at the end: {abs(tool_y[-1] - tool_y[-2]) * app.rate_hz:.6f} m/s")
    print(f"CC_TraceLine weight at the end: {app.ccs['CC_TraceLine'].wy_global:.3f}")
    print(f"active states: {' '.join(session.active_states())}")
    session.stop()


if __name__ == "__main__":
    main()
