# The right arm's task FSM (running_trace_figure_on_barrel_fsm.lua of the manual): the laser
# spot traces a square of side s = 0.08 m on the barrel's surface (radius r = 0.15 m).
# The outputs are (theta [rad], h [m]), so the square is a rectangle of s/r = 0.5333 rad by
# s = 0.08 m about (0, 0). The polygon generator's speed is measured in (theta, h): the
# spot moves at 0.125 m/s along h and at r * 0.125 = 0.019 m/s along theta.
format: 1
kind: task
name: TraceOnBarrel
task: CC_LaserOnBarrel
initial: Waiting
states:
  - name: Waiting
    transitions:
      - {event: e_traceSquareOnBarrel, target: TraceSquareOnBarrel}
  - name: TraceSquareOnBarrel
    entry:
      # starts at the first corner (-0.26666667, -0.04), where the laser points at the start
      - start_generator:
          trajectory:
            type: polygon
            vertices: [[-0.26666667, -0.04], [0.26666667, -0.04], [0.26666667, 0.04],
                       [-0.26666667, 0.04]]
            speed: 0.125
      # the laser task fades in over 0.5 s (the composite task fades the posture out)
      - activate: {ramp: 0.5}
    transitions:
      - {event: e_holdStill, target: HoldStill}
  - name: HoldStill
    end: true   # the intended end: the run rests here, its work done
    entry:
      - stop_generator: {}
      - activate: {}
