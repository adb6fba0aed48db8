# The composite task of the iTaSC 2.0 manual's laser-tracing application
# (composite_task_fsm.lua), the sub-FSM of the iTaSC level's Running state:
#
#   TraceFigureOnTable           sends e_traceCircleOnTable: the left arm traces the circle
#   TraceFigureOnTableAndBarrel  sends e_traceCircleOnTable and e_traceSquareOnBarrel: the
#                                left arm goes on with its circle, the right arm traces
#                                the square on the barrel
#   HoldStill                    sends e_holdStill: the generators stop, the tasks stay on
#
# Timed transitions move on after 6 s and after 10 s more, so a headless run of 20 s visits
# every state (0-6 s, 6-16 s, from 16 s). The user moves on early by sending the event
# e_next (headless: itasc-studio run projects/laser_tracing --event 3:e_next; in a live
# session: POST /api/events {"name": "e_next"}).
format: 1
kind: composite_task
name: laser_tracing
events:
  external: [e_next]
initial: TraceFigureOnTable
states:
  - name: TraceFigureOnTable
    entry:
      - send: e_traceCircleOnTable
      # the posture is the scene's, not a task's: the composite task (which coordinates the
      # tasks) fades it to a small weight while the laser task fades in, so that each task
      # FSM touches only its own task and each task exports as a package
      - activate: {task: CC_PostureLeft, weight: 0.001, ramp: 0.5}
    transitions:
      - {after: 6.0, target: TraceFigureOnTableAndBarrel}
      - {event: e_next, target: TraceFigureOnTableAndBarrel}
  - name: TraceFigureOnTableAndBarrel
    entry:
      - send: e_traceCircleOnTable
      - send: e_traceSquareOnBarrel
      - activate: {task: CC_PostureRight, weight: 0.001, ramp: 0.5}
    transitions:
      - {after: 10.0, target: HoldStill}
      - {event: e_next, target: HoldStill}
  - name: HoldStill
    end: true   # the intended end: the run rests here, its work done
    entry:
      - send: e_holdStill
monitors:
  # informative (in the report's events): the circle is tracked within 1 mm for 0.5 s
  - name: circle_on_track
    when: "error(CC_LaserOnTable) < 0.001 for 0.5 s"
    raise: e_circleOnTrack
    state: TraceFigureOnTable
