# keep_distance: an inequality task (ICRA 2009, "keep a distance range").
#
# A UR5 ("Robot") keeps its tool between 0.20 and 0.30 m from a sphere that moves slowly on
# a horizontal circle, while, at a lower priority, it keeps the tool pointing down. Inside the
# range the distance task asks nothing: the robot moves only when the sphere comes too close
# or goes too far. The range is a hard constraint of the QP solvers (weighted_qp,
# cascade_qp). The WDLS solver cannot express it and approximates it: the distance task is
# off inside the range and becomes "move back to the nearest bound" outside it.
format: 1
name: keep_distance
description: >-
  A UR5 keeps its tool 0.20-0.30 m from a sphere moving on a circle (a range output of the
  distance chain, priority 1) while keeping the tool pointing down (priority 2).
rate_hz: 500

robots:
  - name: Robot
    model: ur5
    base: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}
    # the UR5's home: tool0 at (0.487, 0.109, 0.432) m, pointing down
    q: [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]

objects:
  - name: Table
    model: table
    base: {xyz: [0.45, 0.25, 0.0], rpy: [0.0, 0.0, 0.0]}
    parameters: {size: [0.6, 0.8], height: 0.2}
  - name: Ball
    model: sphere
    parameters: {radius: 0.05}
    # nominal centre; the motion below adds a circle of radius 0.1 m about it
    base: {xyz: [0.387, 0.359, 0.432], rpy: [0.0, 0.0, 0.0]}
    motion:
      type: circle               # displacement of the centre [m], world axes
      center: [0.0, 0.0, 0.0]
      u: [1.0, 0.0, 0.0]         # starts at +0.1 m along x: 0.25 m from the tool
      v: [0.0, 1.0, 0.0]
      radius: 0.1
      speed: 0.05                # [m/s], one turn in 12.6 s
      ramp_time: 1.0

object_frames:
  - name: tool
    body: Robot
    segment: tool0               # z = tool axis
  - name: ball_center
    body: Ball
    segment: center
  - name: top_table
    body: Table
    segment: top

virtual_kinematic_chains:
  # distance chain from the ball's centre to the tool: angles alpha, beta aiming an x axis
  # at the tool, the distance along it, then rx ry rz (regular while the tool stays roughly
  # in the ball frame's x-y plane, as here).
  - name: VKC_Distance
    o1: ball_center
    o2: tool
    chain: distance
  # cartesian chain from the table top to the tool, for the tool's orientation
  - name: VKC_Orientation
    o1: top_table
    o2: tool
    chain: cartesian

constraint_controllers:
  - name: CC_KeepDistance
    vkc: VKC_Distance
    priority: 1
    outputs: [distance]
    ranges: {distance: [0.20, 0.30]}   # a range output: 0.20 <= distance <= 0.30 m
    # K of the bounds K (ymin - d) <= d' <= K (ymax - d) [1/s]: the sphere's motion is not fed
    # forward, so at a bound the distance lags by about (sphere speed) / K = 0.5 mm
    kp: 100.0
    active: true
  - name: CC_ToolDown
    vkc: VKC_Orientation
    priority: 2
    outputs: [rx, ry, rz]
    kp: 10.0
    active: true
    trajectory:
      type: setpoint             # tool z along the table's -z, tool x along the table's -y
      value: [3.141592653589793, 0.0, 1.5707963267948966]

solver:
  name: Solver
  type: cascade_qp
  joint_limits: {margin: 0.02, gain: 10.0}
