# The left arm's task FSM (running_trace_figure_on_table_fsm.lua of the manual): the laser
# spot on the table traces a circle of radius 0.1 m about the table top's centre.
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
      # starts at (0.1, 0), where the laser points at the start (project.yaml's q); the
      # speed rises smoothly over 1 s (ramp_time)
      - start_generator:
          trajectory: {type: circle, center: [0.0, 0.0], u: [1.0, 0.0], v: [0.0, 1.0],
                       radius: 0.1, speed: 0.05, ramp_time: 1.0}
      # hand the arm over from its posture task to the laser task in 0.5 s: both weights
      # ramp (a cross-fade), so the joint velocities do not jump
      - activate: {ramp: 0.5}
    transitions:
      # a second e_traceCircleOnTable (from TraceFigureOnTableAndBarrel) changes nothing
      - {event: e_holdStill, target: HoldStill}
  - name: HoldStill
    end: true   # the intended end: the run rests here, its work done
    entry:
      - stop_generator: {}
      - activate: {}
