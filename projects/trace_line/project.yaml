# trace_line: the example configuration of the iTaSC 2.0 manual (itasc_configuration.lua).
#
# A Panda ("Robot") traces a 30 cm straight line back and forth over a table ("Table"),
# 5 cm above its top, tool pointing down. The names are the manual's:
#   addRobot("Robot", RobotLocation)          addRobot("Table", TableLocation)
#   addObjectFrame("endEffector_robot", "ee", "Robot")
#   addObjectFrame("top_table", "top", "Table")
#   addVirtualKinematicChain("VKC_TraceLine", "endEffector_robot", "top_table")
#   addConstraintController("CC_TraceLine", "endEffector_robot", "top_table", "VKC_TraceLine", 1)
#   addSolver("Solver")
format: 1
name: trace_line
description: >-
  The iTaSC 2.0 manual's example: a Panda traces a 30 cm line back and forth, 5 cm above
  a table, tool pointing down.
rate_hz: 500

robots:
  - name: Robot
    model: panda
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
    kp: 10.0                       # [1/s]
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
