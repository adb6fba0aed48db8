"""The ``mujoco`` driver: the robot with its dynamics, simulated by MuJoCo (extra ``sim``).

The robot's inertias, joint limits and torque limits come from its URDF
(:mod:`studio.drivers.mujoco_model`). The engine commands joint velocities ``q̇d``; a
joint servo at the physics rate ``1/timestep`` tracks them, as a robot's joint controller
would:

* the command is saturated at the velocity limits, and taken ``command_delay`` seconds
  after it was written (a communication and computation delay);
* the servo integrates it into a reference position ``q_r`` (``q_r ← q_r + h q̇d`` per
  physics step ``h``, kept inside the position limits) and asks the joint acceleration
  ``a = ω² (q_r − q) + 2 ζ ω (q̇d − q̇)`` with ``ω = 2π bandwidth_hz`` and
  ``ζ = damping_ratio``;
* the torque ``τ = M(q) a + c(q, q̇) + g(q)`` (with ``gravity_compensation``; else without
  ``c + g``) is clipped at the URDF's effort limits (times ``torque_limit_scale``) and
  applied; MuJoCo integrates the rigid-body dynamics under gravity.

``read()`` gives ``q`` and ``q̇`` with optional Gaussian noise (``noise_q``,
``noise_qdot``, seeded). Holding (stop, fault, a paused run) commands zero velocity from
the current position: the servo holds the robot there against gravity.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np
from pydantic import Field

from studio.drivers.base import (
    DriverOptions,
    DriverSetup,
    DriverStatus,
    JointReading,
    RobotDriver,
)
from studio.spatial import FloatArray


class MujocoOptions(DriverOptions):
    """Options of the ``mujoco`` driver (SI units)."""

    timestep: float = Field(default=0.001, gt=0, le=0.01,
                            description="physics step h [s] (the servo runs at 1/h)")
    bandwidth_hz: float = Field(default=10.0, gt=0, le=1000,
                                description="joint servo bandwidth ω/2π [Hz]")
    damping_ratio: float = Field(default=1.0, gt=0, le=10, description="joint servo ζ")
    gravity: bool = Field(default=True, description="gravity acts on the robot")
    gravity_compensation: bool = Field(
        default=True, description="the servo adds the bias torques c(q, q̇) + g(q)")
    torque_limit_scale: float = Field(default=1.0, gt=0, le=1000,
                                      description="factor on the URDF's effort limits")
    command_delay: float = Field(default=0.0, ge=0, le=1.0,
                                 description="delay [s] from write() to the servo")
    noise_q: float = Field(default=0.0, ge=0, le=1.0,
                           description="std of the measured joint positions [rad, m]")
    noise_qdot: float = Field(default=0.0, ge=0, le=10.0,
                              description="std of the measured joint velocities")
    seed: int = Field(default=0, ge=0, description="seed of the sensor noise")
    contacts: bool = Field(default=True,
                           description="collision meshes of the robot against the objects")


class MujocoDriver(RobotDriver):
    """A robot simulated by MuJoCo behind the robot interface (see the module docstring)."""

    type_name = "mujoco"
    Options = MujocoOptions

    def __init__(self, options: DriverOptions | None = None) -> None:
        super().__init__(options)
        assert isinstance(self.options, MujocoOptions)
        self.mujoco_options: MujocoOptions = self.options
        self.model: Any = None
        self.data: Any = None
        self.dropped_meshes: list[str] = []
        self._queue: deque[tuple[float, FloatArray]] = deque()

    # ---------------------------------------------------------------------- lifecycle
    def _configure(self, setup: DriverSetup) -> None:
        try:
            import mujoco
        except ImportError as error:
            raise ValueError("the mujoco driver needs MuJoCo: install the extra 'sim' "
                             "(uv sync --extra sim, or pip install 'itasc-studio[sim]')"
                             ) from error
        from studio.drivers.mujoco_model import compile_robot

        o = self.mujoco_options
        robot = compile_robot(setup.model, setup.project_dir, setup.joint_names,
                              setup.T_world_base, setup.objects, contacts=o.contacts,
                              timestep=o.timestep, gravity=o.gravity)
        self._mujoco = mujoco
        self.model, self.data = robot.model, mujoco.MjData(robot.model)
        self.dropped_meshes = robot.dropped
        self._qpos, self._dofs = robot.qpos_index, robot.dof_index
        self._torque_limit = robot.torque_limit * o.torque_limit_scale
        n, nv = len(setup.joint_names), robot.model.nv
        self._lower, self._upper = setup.lower, setup.upper
        self._velocity_limit = setup.velocity_limit
        self.data.qpos[self._qpos] = np.clip(setup.q0, setup.lower, setup.upper)
        mujoco.mj_forward(self.model, self.data)
        self._q_ref = self.data.qpos[self._qpos].copy()
        self._command_now = np.zeros(n)
        self._zero = np.zeros(n)
        self._acceleration = np.zeros(nv)
        self._torque = np.zeros(nv)
        omega = 2.0 * np.pi * o.bandwidth_hz
        self._kp, self._kd = omega * omega, 2.0 * o.damping_ratio * omega
        self._rng = np.random.default_rng(o.seed)
        self._period = setup.period_s
        self.velocity_saturations = np.zeros(n, dtype=np.int64)
        self.position_saturations = np.zeros(n, dtype=np.int64)
        self.torque_saturations = np.zeros(n, dtype=np.int64)
        self._queue.clear()

    def _command(self, qdot_desired: FloatArray) -> None:
        limit = self._velocity_limit
        over = np.abs(qdot_desired) > limit
        if over.any():
            self.velocity_saturations += over
            qdot_desired = np.clip(qdot_desired, -limit, limit)
        command = np.array(qdot_desired, dtype=float)
        if self.mujoco_options.command_delay > 0.0:
            self._queue.append((self.data.time + self.mujoco_options.command_delay, command))
        else:
            self._command_now = command

    def _hold(self) -> None:
        if self.data is None:
            return
        self._queue.clear()
        self._command_now = self._zero
        self._q_ref = self.data.qpos[self._qpos].copy()

    # -------------------------------------------------------------------- simulation
    def advance(self, dt: float) -> None:
        """One servo tick of the watchdog, then the physics over ``dt`` [s] in steps of
        ``timestep`` (at least one)."""
        self.servo_tick(float(self.data.time))
        steps = max(1, round(dt / self.model.opt.timestep))
        for _ in range(steps):
            self._physics_step()

    def _physics_step(self) -> None:
        mujoco, model, data = self._mujoco, self.model, self.data
        h = model.opt.timestep
        queue = self._queue
        while queue and queue[0][0] <= data.time + 1e-9:
            self._command_now = queue.popleft()[1]
        command = self._command_now if self.status is DriverStatus.RUNNING else self._zero
        q_ref = self._q_ref
        q_ref += h * command
        outside = (q_ref < self._lower) | (q_ref > self._upper)
        if outside.any():
            self.position_saturations += outside
            np.clip(q_ref, self._lower, self._upper, out=q_ref)
        mujoco.mj_step1(model, data)
        dofs = self._dofs
        acceleration = self._acceleration
        acceleration[dofs] = (self._kp * (q_ref - data.qpos[self._qpos])
                              + self._kd * (command - data.qvel[dofs]))
        torque = self._torque
        mujoco.mj_mulM(model, data, torque, acceleration)
        if self.mujoco_options.gravity_compensation:
            torque += data.qfrc_bias
        joint_torque = torque[dofs]
        limit = self._torque_limit
        over = np.abs(joint_torque) > limit
        if over.any():
            self.torque_saturations += over
            joint_torque = np.clip(joint_torque, -limit, limit)
        data.qfrc_applied[dofs] = joint_torque
        mujoco.mj_step2(model, data)

    def read(self) -> JointReading:
        data, o = self.data, self.mujoco_options
        q = data.qpos[self._qpos].copy()
        qdot = data.qvel[self._dofs].copy()
        if o.noise_q > 0.0:
            q += self._rng.normal(0.0, o.noise_q, q.shape)
        if o.noise_qdot > 0.0:
            qdot += self._rng.normal(0.0, o.noise_qdot, qdot.shape)
        return JointReading(q, qdot, float(data.time), self.status)

    # ------------------------------------------------------------------------- report
    def saturations(self) -> dict[str, Any]:
        return {"velocity": self.velocity_saturations, "position": self.position_saturations}

    def report(self) -> dict[str, Any]:
        report = super().report()
        joints = self.setup.joint_names if self.setup is not None else []
        report["torque_saturations"] = {
            joints[i]: int(c) for i, c in enumerate(self.torque_saturations) if c}
        report["dropped_meshes"] = list(self.dropped_meshes)
        return report
