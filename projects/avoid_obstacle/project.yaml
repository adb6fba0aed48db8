# avoid_obstacle: the manual's line (projects/trace_line) while a box crosses the workspace.
#
# A Panda traces the 30 cm line 5 cm above the table, back and forth, at priority 2. A box
# (10 cm) moves on a known path through the space above the line, 17 cm over the table,
# once in 20 s. The hand, the forearm (panda_link5) and the elbow (panda_link4) keep 3 cm
# from it: collision pairs at priority 1, above the line, switched on within 10 cm. While
# the box passes, the line gives way (the report's collisions section says how far); the
# rest of the time it is traced exactly. The hand also keeps 1 cm from the robot's own
# links 0-4 (self-collision pairs).
format: 1
name: avoid_obstacle
description: >-
  A Panda traces the manual's line while a box crosses its workspace; hand, forearm and
  elbow keep 3 cm from the box (priority 1, above the line) and the hand 1 cm from the
  robot's own links.
rate_hz: 500

robots:
  - name: Robot
    model: panda
    base: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}
    q: [-0.08197, -0.39602, -0.25369, -2.41234, -0.10797, 2.02545, 0.51619]

objects:
  - name: Table
    model: table
    base: {xyz: [0.4, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}
    parameters: {size: [0.6, 0.8], height: 0.3}
  - name: Obstacle
    model: box
    # nominal pose of the box's bottom centre; the motion moves it along y
    base: {xyz: [0.4, -0.9, 0.47], rpy: [0.0, 0.0, 0.0]}
    parameters: {size: [0.1, 0.1, 0.1]}
    motion:
      type: line                 # displacement of the base [m], world axes
      start: [0.0, 0.0, 0.0]
      end: [0.0, 1.8, 0.0]
      speed: 0.09                # [m/s]: 20 s for the pass

object_frames:
  - name: endEffector_robot
    body: Robot
    segment: panda_hand_tcp
  - name: top_table
    body: Table
    segment: top

virtual_kinematic_chains:
  - name: VKC_TraceLine
    o1: endEffector_robot
    o2: top_table
    chain: cartesian

constraint_controllers:
  - name: CC_TraceLine
    vkc: VKC_TraceLine
    priority: 2
    outputs: [x, y, z, rx, ry, rz]
    kp: 10.0
    weights: 1.0
    active: true
    trajectory:
      type: line
      start: [0.0, -0.15, 0.05, 3.141592653589793, 0.0, 0.0]
      end: [0.0, 0.15, 0.05, 3.141592653589793, 0.0, 0.0]
      speed: 0.1
      repeat: back_and_forth

collisions:
  max_rows: 6
  pairs:
    - {name: hand_box, body1: Robot, link1: panda_hand, body2: Obstacle, d_s: 0.03, d_i: 0.10,
       priority: 1, xi: 0.3}
    - {name: forearm_box, body1: Robot, link1: panda_link5, body2: Obstacle, d_s: 0.03,
       d_i: 0.10, priority: 1, xi: 0.3}
    - {name: elbow_box, body1: Robot, link1: panda_link4, body2: Obstacle, d_s: 0.03,
       d_i: 0.10, priority: 1, xi: 0.3}
    - {name: hand_self, body1: Robot, link1: panda_hand, body2: Robot, d_s: 0.01, d_i: 0.03,
       priority: 1, xi: 0.3}

solver:
  name: Solver
  type: weighted_qp
