"""The skills on a real :class:`~studio.application.Application` (ApplicationContext)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from studio.application import Application
from studio.skills import (
    Activate,
    ApplicationContext,
    SetGain,
    SetSetpoint,
    SetWeights,
    SkillError,
    SkillFileError,
    SkillNames,
    StartGenerator,
    StateMachine,
    StopGenerator,
    Supervisor,
)


def make_app() -> Application:
    app = Application(rate_hz=500)
    app.add_robot("Robot", "panda")
    app.add_robot("Table", "table", T_world_base=pin.SE3(np.eye(3), np.array([0.5, 0.0, 0.0])))
    app.add_object_frame("ee", "panda_hand_tcp", "Robot")
    app.add_object_frame("top", "top", "Table")
    app.add_virtual_kinematic_chain("VKC", "ee", "top", "cartesian")
    app.add_constraint_controller("CC_pos", "ee", "top", "VKC", 1, outputs=["x", "y", "z"], kp=5.0)
    app.add_solver("Solver")
    return app


def task_fsm() -> StateMachine:
    sm = StateMachine("Position", task="CC_pos")
    sm.external("e_hold")
    move = sm.state("Move", entry=[SetGain(kp=(4.0,)), SetWeights(weights=(1.0, 1.0, 0.5))])
    move.entry += [StartGenerator(), Activate(ramp=0.1)]
    move.on("e_hold", "Hold")
    sm.state("Hold", entry=[StopGenerator(), SetSetpoint(value=(0.0, 0.0, 0.3))])
    sm.monitor("near", "error(CC_pos) < 10 and feature(VKC.z) > -5", "e_near")
    return sm


def test_supervisor_drives_an_application() -> None:
    app = make_app()
    assert not app.configured
    names = SkillNames.from_application(app)
    assert names.ccs == {"CC_pos": ["x", "y", "z"]} and "VKC.z" in (names.features or ())
    supervisor = Supervisor(ApplicationContext(app), tasks=[task_fsm()], names=names)
    supervisor.configure()
    assert app.configured  # configured by the iTaSC FSM's Configuring state
    supervisor.start()
    cc = app.ccs["CC_pos"]
    assert cc.kp.tolist() == [4.0] * 3 and cc.wy_local.tolist() == [1.0, 1.0, 0.5]
    weights = []
    for _ in range(60):
        if supervisor.running:
            app.tick()
        supervisor.step(app.time)
        weights.append(cc.wy_global)
    assert weights[0] == pytest.approx(0.02) and weights[49] == 1.0 and weights[-1] == 1.0
    assert any(e.name == "e_near" for e in supervisor.events)
    supervisor.send("e_hold")
    app.tick()
    supervisor.step(app.time)
    app.tick()
    assert cc.yd.tolist() == [0.0, 0.0, 0.3]
    context = supervisor.context
    assert context.signal("error", "CC_pos") == pytest.approx(float(np.linalg.norm(cc.error)))
    assert context.signal("y", "CC_pos.z") == pytest.approx(float(cc.y[2]))
    q1 = app.robots.q[0] if app.robots is not None else None
    assert context.signal("joint", "Robot.panda_joint1") == q1
    supervisor.emergency()
    assert cc.wy_global == 0.0 and supervisor.in_emergency


def test_application_context_reports_bad_names_and_payloads() -> None:
    app = make_app()
    app.configure()
    context = ApplicationContext(app)
    with pytest.raises(SkillError, match="unknown task 'CC_nope'"):
        context.set_global_weight("CC_nope", 1.0)
    with pytest.raises(SkillError, match="has outputs x, y, z"):
        context.signal("error", "CC_pos.rz")
    with pytest.raises(SkillError, match="trajectory 'circle'"):
        context.start_generator("CC_pos", {"type": "circle", "radius": 0.1})
    with pytest.raises(SkillError, match="give 1 or 3"):
        context.set_gain("CC_pos", [1.0, 2.0])


def test_names_of_the_application_validate_actions() -> None:
    app = make_app()
    sm = StateMachine("Position", task="CC_pos")
    sm.state("A", entry=[SetSetpoint(value=(1.0,)), StartGenerator(trajectory={"type": "line"})])
    sm.monitor("m", "joint(Robot.nope) > 1", "e_m")
    with pytest.raises(SkillFileError) as info:
        Supervisor(ApplicationContext(app), tasks=[sm], names=SkillNames.from_application(app))
    messages = "\n".join(i.message for i in info.value.issues)
    assert "set_setpoint needs 3 values" in messages
    assert "trajectory 'line': missing key(s)" in messages
    assert "unknown joint 'Robot.nope'" in messages
