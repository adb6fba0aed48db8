# running_trace_figure_on_table_fsm.lua: the left arm's laser on the table.
format: 1
kind: task
name: TraceOnTable
task: CC_LaserOnTable
initial: Waiting
states:
  - name: Waiting
    transitions:
      - {event: e_traceCircleOnTable, target: TraceCircleOnTable}
  - name: TraceCircleOnTable
    entry:
      - start_generator:
          trajectory: {type: circle, center: [0.0, 0.0], u: [1.0, 0.0], v: [0.0, 1.0],
                       radius: 0.1, speed: 0.05, ramp_time: 0.5}
      - activate: {ramp: 0.5}
    transitions:
      - {event: e_holdStill, target: HoldStill}
  - name: HoldStill
    entry:
      - stop_generator: {}
      - activate: {}
