# The composite task of the iTaSC 2.0 manual's laser-tracing application
# (composite_task_fsm.lua): first the left arm traces a circle on the table, then both
# arms trace (circle on the table, square on the barrel), then both hold still.
# Timed transitions move on (7 s, then 8 s), so a 20 s run visits every state; the user
# can move on earlier by sending e_next (itasc-studio run --event T:e_next).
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
    transitions:
      - {after: 7.0, target: TraceFigureOnTableAndBarrel}
      - {event: e_next, target: TraceFigureOnTableAndBarrel}
  - name: TraceFigureOnTableAndBarrel
    entry:
      - send: e_traceCircleOnTable
      - send: e_traceSquareOnBarrel
    transitions:
      - {after: 8.0, target: HoldStill}
      - {event: e_next, target: HoldStill}
  - name: HoldStill
    entry:
      - send: e_holdStill
monitors:
  # informative: raised once the circle is tracked within 1 mm for half a second
  - name: circle_on_track
    when: "error(CC_LaserOnTable) < 0.001 for 0.5 s"
    raise: e_circleOnTrack
    state: TraceFigureOnTable
