# running_trace_line_on_barrel_fsm.lua: the right arm's laser on the barrel.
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
      - start_generator:
          trajectory: {type: square, center: [0.0, 0.0], side: 0.08, u: [1.0, 0.0],
                       v: [0.0, 1.0], speed: 0.04}
      - activate: {ramp: 0.5}
    transitions:
      - {event: e_holdStill, target: HoldStill}
  - name: HoldStill
    entry:
      - stop_generator: {}
      - activate: {}
