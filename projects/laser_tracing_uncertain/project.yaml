# laser_tracing_uncertain: laser_tracing (projects/laser_tracing) with a barrel whose true
# position is 3 cm off its nominal one (docs/estimation.md).
#
# The barrel has two uncertainty coordinates x, y (translations of its base along the world
# axes, initial estimate 0 = the nominal pose, sigma 5 cm). In simulation its true position
# is (x, y) = (+0.010, +0.028) m from the nominal one. The right arm's laser (laser_right)
# is also a simulated laser distance sensor: a ray cast along the beam against the TRUE
# barrel, 1 mm noise, 100 Hz, 2 % dropouts. An extended Kalman filter corrects the barrel's
# estimate from the readings; the VKC's o1 frame (barrel_axis) follows the ESTIMATE, so
# the square is traced relative to what is believed, and ends up on the true barrel once
# the estimate has converged. A distance along the beam observes the barrel's position
# along the beam: while the laser waits (0-6 s) only that component; the square's theta
# sweep (6-16 s) turns the beam by +-15 degrees, so y becomes observable too.
#
#   itasc-studio run projects/laser_tracing_uncertain --duration 20 --out /tmp/u.json
#
# The rest is laser_tracing's:
# laser_tracing: the laser-tracing application of the iTaSC 2.0 manual.
#
# Two Pandas stand side by side, facing +x: "LeftArm" at y = +0.5 m, "RightArm" at
# y = -0.5 m. Each carries a laser pointer on its hand (the object frames laser_left and
# laser_right = panda_hand_tcp: the beam runs along the frame's z axis). In front of the
# left arm is a table, in front of the right arm a barrel (a cylinder of radius 0.15 m).
#
# * CC_LaserOnTable ("laser on a plane" VKC): the left laser's spot traces a circle of
#   radius 0.1 m on the table top (outputs x, y in the table-top frame).
# * CC_LaserOnBarrel ("laser on a cylinder" VKC): the right laser's spot traces a square of
#   side 0.08 m on the barrel's surface (outputs theta [rad], h [m]: a square of side s on
#   the surface is a rectangle of s/r = 0.533 rad by s = 0.08 m in (theta, h)).
# * CC_TableDistance, CC_BarrelDistance: each beam's length d stays in [0.15, 0.45] m (range
#   outputs: hard constraints of the QP solver, always on).
# * CC_PostureLeft, CC_PostureRight: each arm holds its joints where it starts, at a low
#   priority; when a laser task switches on, its skill fades the arm's posture weight to
#   0.001 while the laser task's weight rises (so the joint velocities do not jump).
#
# The skills (skills/composite_task.yaml, skills/tasks/*.yaml) switch the laser tasks on
# and off, as the manual's composite task does: TraceFigureOnTable (0-6 s: the circle),
# TraceFigureOnTableAndBarrel (6-16 s: circle and square), HoldStill (from 16 s: the
# generators stop, the tasks stay active). The user moves on early with the event e_next:
#   itasc-studio run projects/laser_tracing --duration 20 --event 3:e_next --event 8:e_next
format: 1
name: laser_tracing_uncertain
description: >-
  laser_tracing with the barrel 3 cm off where it is believed to be, found while tracing:
  the right laser also measures distances (1 mm noise, dropouts) and a Kalman filter
  corrects the barrel's estimate, so the square ends up on the true barrel.
rate_hz: 500

robots:
  - name: LeftArm
    model: panda
    base: {xyz: [0.0, 0.5, 0.0], rpy: [0.0, 0.0, 0.0]}
    # the laser points at the circle's first point (x = 0.1, y = 0 on the table top), beam
    # perpendicular, d = 0.3 m: computed once by running a setpoint task
    # (projects/laser_tracing/compute_initial_q.py)
    q: [0.0, 0.079879, 0.0, -1.257762, 0.0, 1.33764, 0.785]
  - name: RightArm
    model: panda
    base: {xyz: [0.0, -0.5, 0.0], rpy: [0.0, 0.0, 0.0]}
    # the laser points at the square's first corner (theta = -0.2667 rad, h = -0.04 m),
    # beam perpendicular, d = 0.3 m: computed once by running a setpoint task
    # (projects/laser_tracing/compute_initial_q.py)
    q: [-0.906974, -0.906941, 0.850297, -2.395425, -0.161525, 3.28422, 0.785]

objects:
  - name: Table
    model: table
    base: {xyz: [0.45, 0.5, 0.0], rpy: [0.0, 0.0, 0.0]}
    parameters: {size: [0.5, 0.6], height: 0.3}
  - name: Barrel
    model: barrel
    base: {xyz: [0.95, -0.5, 0.0], rpy: [0.0, 0.0, 0.0]}   # the NOMINAL pose
    parameters: {radius: 0.15, height: 0.9}
    uncertainty:
      coordinates:
        - {name: x, axis: x, initial: 0.0, sigma: 0.05}
        - {name: y, axis: y, initial: 0.0, sigma: 0.05}
      truth: {x: 0.010, y: 0.028}      # simulation only: the barrel is 3 cm off
      sensors:
        - {name: laser_right_distance, frame: laser_right, sigma: 0.001, rate_hz: 100,
           dropout: 0.02, max_range: 2.0, seed: 7}

object_frames:
  - name: laser_left               # the left laser pointer: beam along z
    body: LeftArm
    segment: panda_hand_tcp
  - name: laser_right              # the right laser pointer: beam along z
    body: RightArm
    segment: panda_hand_tcp
  - name: table_top                # o1 of the plane chain: centre of the table top, z up
    body: Table
    segment: top
  - name: barrel_axis              # o1 of the cylinder chain: on the axis, 0.7 m up, z up;
    body: Barrel                   # turned by pi so that theta = 0 faces the robots (-x)
    segment: base
    offset: {xyz: [0.0, 0.0, 0.7], rpy: [0.0, 0.0, 3.141592653589793]}

virtual_kinematic_chains:
  # o1 = the surface frame, o2 = the laser: spot (x, y) on the table top, beam angles
  # beam_rx, beam_ry, beam_rz (0 = perpendicular) and the beam length d
  - name: VKC_LaserOnTable
    o1: table_top
    o2: laser_left
    chain: laser_on_plane
  # spot angle theta and height h on the cylinder about barrel_axis's z, beam angles, d
  - name: VKC_LaserOnBarrel
    o1: barrel_axis
    o2: laser_right
    chain: laser_on_cylinder
    parameters: {radius: 0.15}

constraint_controllers:
  # priority 1 (hard): the beam lengths stay in range; inside it they ask nothing
  - name: CC_TableDistance
    vkc: VKC_LaserOnTable
    priority: 1
    outputs: [d]
    ranges: {d: [0.15, 0.45]}
    kp: 10.0                       # K of the bounds K (dmin - d) <= d' <= K (dmax - d) [1/s]
    active: true
  - name: CC_BarrelDistance
    vkc: VKC_LaserOnBarrel
    priority: 1
    outputs: [d]
    ranges: {d: [0.15, 0.45]}
    kp: 10.0
    active: true
  # priority 2: the figures; switched on by the skills (skills/tasks/*.yaml), which also
  # give the trajectories (a circle, a square)
  - name: CC_LaserOnTable
    vkc: VKC_LaserOnTable
    priority: 2
    outputs: [x, y]
    kp: 20.0                       # [1/s]
  - name: CC_LaserOnBarrel
    vkc: VKC_LaserOnBarrel
    priority: 2
    outputs: [theta, h]
    kp: 20.0
  # priority 3: each arm holds its initial joint positions (the default trajectory holds
  # the outputs where they start); weight 1 while the arm waits, 0.001 while it traces
  - name: CC_PostureLeft
    priority: 3
    outputs: [LeftArm.panda_joint1, LeftArm.panda_joint2, LeftArm.panda_joint3,
              LeftArm.panda_joint4, LeftArm.panda_joint5, LeftArm.panda_joint6,
              LeftArm.panda_joint7]
    kp: 1.0
    active: true
  - name: CC_PostureRight
    priority: 3
    outputs: [RightArm.panda_joint1, RightArm.panda_joint2, RightArm.panda_joint3,
              RightArm.panda_joint4, RightArm.panda_joint5, RightArm.panda_joint6,
              RightArm.panda_joint7]
    kp: 1.0
    active: true

solver:
  name: Solver
  # one QP: level 1 hard (the distance ranges), levels 2 and 3 soft with their weights, so
  # that the skills' weight ramps blend the posture into the laser tasks smoothly
  # (cascade_qp tracks about 0.1 mm better, but its strict levels ignore those ramps, and
  # its three QPs per tick cost about twice as much)
  type: weighted_qp
  joint_limits: {margin: 0.02, gain: 10.0}
