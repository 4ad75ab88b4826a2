# Three AGVs with several goals each (service times in steps at every goal) and release times,
# on the built-in concave-trap map. Each AGV parks at its last goal.
#   agvplan fleet examples/fleet/concave_trap_tasks.yaml --method sipp --execute --delay-prob 0.1
map: concave_trap
connectivity: 8
agvs:
  - id: agv1
    start: [0, 0]
    release: 0
    goals:
      - {cell: [10, 10], service: 3}
      - {cell: [19, 19], service: 0}
  - id: agv2
    start: [19, 0]
    release: 2
    goals:
      - {cell: [0, 19], service: 2}
      - [5, 5]
  - id: agv3
    start: [0, 10]
    release: 4
    goals:
      - {cell: [19, 10], service: 4}
