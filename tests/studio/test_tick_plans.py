"""What the tick prepares ahead (the scene's kinematics plan, a CC's output indices, the
VKC's LAPACK buffers) is made again by structural edits of a running application: an
application edited live ticks exactly like one built with the edit from the start."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from studio.application import Application
from studio.spatial import pose_from_xyz_rpy
from studio.tasks.trajectories import Line

Q_OVER_TABLE = [-0.08197, -0.39602, -0.25369, -2.41234, -0.10797, 2.02545, 0.51619]
LINE = Line([0.0, -0.15, 0.05, math.pi, 0.0, 0.0], [0.0, 0.15, 0.05, math.pi, 0.0, 0.0],
            speed=0.1, repeat="back_and_forth")


def trace_line(*, extra_robot: bool = False) -> Application:
    """The trace_line task, configured (optionally with a second Panda added last)."""
    app = Application(rate_hz=500)
    app.add_robot("Robot", "panda", q=Q_OVER_TABLE)
    app.add_robot("Table", "table", T_world_base=pose_from_xyz_rpy((0.4, 0.0, 0.0), (0, 0, 0)),
                  parameters={"size": [0.6, 0.8], "height": 0.3})
    if extra_robot:
        add_second_panda(app)
    app.add_object_frame("endEffector_robot", "panda_hand_tcp", "Robot")
    app.add_object_frame("top_table", "top", "Table")
    app.add_virtual_kinematic_chain("VKC_TraceLine", "endEffector_robot", "top_table")
    app.add_constraint_controller("CC_TraceLine", "endEffector_robot", "top_table",
                                  "VKC_TraceLine", 1, kp=10.0, active=True, trajectory=LINE)
    app.add_solver("Solver")
    app.configure()
    return app


def add_second_panda(app: Application) -> None:
    app.add_robot("Other", "panda", T_world_base=pose_from_xyz_rpy((1.2, 0.0, 0.0), (0, 0, 0)))


def add_elbow_task(app: Application) -> None:
    """A second frame, VKC and CC (switched off: WDLS skips a level of zero weights)."""
    app.add_object_frame("elbow", "panda_link4", "Robot")
    app.add_virtual_kinematic_chain("VKC_Elbow", "top_table", "elbow")
    app.add_constraint_controller("CC_Elbow", "top_table", "elbow", "VKC_Elbow", 2,
                                  outputs=["z", "x"], kp=2.0, active=False)


def assert_rows_are_recomputed_exactly(app: Application) -> None:
    """Every CC's rows equal ``Cq + Cf H`` and its ``y`` equals ``Cf χf + Cq q``, and every
    frame on a robot has pinocchio's pose and Jacobian at ``q`` (fresh data)."""
    assert app.robots is not None
    q = app.last_tick_q
    for level in app.levels:
        assert np.all(np.isfinite(level.A))
    for cc in app.ccs.values():
        H = cc.vkc.H if cc.vkc is not None else np.zeros((0, q.size))
        features = cc.vkc.feature_coordinates if cc.vkc is not None else np.zeros(0)
        rows = np.zeros((cc.dimension, q.size))
        cc.write_jacobian(rows)
        np.testing.assert_allclose(rows, cc.Cq + cc.Cf @ H, rtol=0, atol=1e-15)
        np.testing.assert_allclose(cc.measure(q), cc.Cf @ features + cc.Cq @ q, rtol=0,
                                   atol=1e-15)
    for frame in app.scene.object_frames.values():
        if not frame.on_robot:
            continue
        robot = app.scene.robots[frame.body]
        data = robot.model.createData()
        columns = app.scene.joint_columns(frame.body)
        pin.computeJointJacobians(robot.model, data, q[columns])
        pin.updateFramePlacements(robot.model, data)
        assert frame.T_world_frame.isApprox(data.oMf[frame.pin_frame_id], 1e-14)
        expected = np.zeros((6, q.size))
        expected[:, columns] = pin.getFrameJacobian(robot.model, data, frame.pin_frame_id,
                                                    pin.WORLD)
        np.testing.assert_array_equal(frame.J_world_frame, expected)


def run(app: Application, ticks: int) -> np.ndarray:
    rows = []
    for _ in range(ticks):
        app.tick()
        assert app.robots is not None
        rows.append(app.robots.q[:7].copy())
    return np.array(rows)


def test_a_task_added_and_removed_live_leaves_the_run_as_it_was() -> None:
    reference = run(trace_line(), 120)
    app = trace_line()
    first = run(app, 40)
    add_elbow_task(app)
    middle = run(app, 40)
    assert_rows_are_recomputed_exactly(app)
    assert app.ccs["CC_Elbow"].y.shape == (2,)
    app.remove_constraint_controller("CC_Elbow")
    app.remove_virtual_kinematic_chain("VKC_Elbow")
    app.remove_object_frame("elbow")
    last = run(app, 40)
    assert_rows_are_recomputed_exactly(app)
    np.testing.assert_array_equal(np.vstack([first, middle, last]), reference)


def test_a_robot_added_live_ticks_like_one_built_with_it() -> None:
    built = trace_line(extra_robot=True)
    edited = trace_line()
    add_second_panda(edited)  # live: the stacked joints grow, the plans are made again
    assert edited.scene.n_joints == built.scene.n_joints == 14
    np.testing.assert_array_equal(run(edited, 60), run(built, 60))
    assert_rows_are_recomputed_exactly(edited)
    edited.remove_body("Other")
    np.testing.assert_array_equal(run(edited, 20)[:, :7], run(trace_line(), 80)[60:])
