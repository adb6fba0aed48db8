# trace_line_mujoco: projects/trace_line with the Panda's dynamics simulated by MuJoCo.
#
# The task is trace_line's (a 30 cm line back and forth, 5 cm above the table, tool down);
# only the robot's driver differs: instead of an ideal velocity integrator, MuJoCo
# simulates the Panda's rigid-body dynamics under gravity, its joint torque limits, and a
# joint servo that receives the commanded velocities 4 ms late. At the project's Kp the
# line is traced within a fraction of a millimetre; at 20x that Kp the delay makes the
# loop unstable (the Teach workspace's dynamics tutorial shows it).
format: 1
name: trace_line_mujoco
description: >-
  trace_line on a Panda with dynamics: MuJoCo simulates its inertias, torque limits and
  gravity, a joint servo tracks the commanded velocities 4 ms late. Raise Kp to see why a
  high gain is dangerous.
rate_hz: 500

robots:
  - name: Robot
    model: panda
    # the robot's dynamics in MuJoCo (extra `sim`; docs/drivers.md): a 10 Hz joint servo
    # tracks the solver's joint velocities, which reach it 4 ms after they were written
    driver:
      type: mujoco
      bandwidth_hz: 10.0
      command_delay: 0.004
    base: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}
    # starts with the tool at the line's first end (found by running the task once)
    q: [-0.08197, -0.39602, -0.25369, -2.41234, -0.10797, 2.02545, 0.51619]

objects:
  - name: Table
    model: table
    base: {xyz: [0.4, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}
    parameters: {size: [0.6, 0.8], height: 0.3}

object_frames:
  - name: endEffector_robot
    body: Robot
    segment: panda_hand_tcp        # the manual's "ee"
  - name: top_table
    body: Table
    segment: top                   # centre of the table top, z up

virtual_kinematic_chains:
  # Cartesian chain o1 -> o2: position x, y, z [m] of the table top's centre seen from the
  # tool, then the angles rx, ry, rz [rad] (tool pointing down: rx = pi).
  - name: VKC_TraceLine
    o1: endEffector_robot
    o2: top_table
    chain: cartesian

constraint_controllers:
  - name: CC_TraceLine
    vkc: VKC_TraceLine
    priority: 1
    outputs: [x, y, z, rx, ry, rz]
    kp: 10.0                       # [1/s]; at 200 the 4 ms delay makes the loop oscillate
    weights: 1.0
    active: true                   # Wy_global = 1 from the start (no skill switches it yet)
    trajectory:
      # the tool moves along the table's y axis: seen from the tool, the table centre's y
      # runs from -0.15 to 0.15 m while x = 0, z = 0.05 m (5 cm above) and the angles hold.
      type: line
      start: [0.0, -0.15, 0.05, 3.141592653589793, 0.0, 0.0]
      end: [0.0, 0.15, 0.05, 3.141592653589793, 0.0, 0.0]
      speed: 0.1                   # [m/s]
      repeat: back_and_forth

solver:
  name: Solver
  type: wdls
