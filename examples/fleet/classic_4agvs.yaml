# Four AGVs on the paper's classic 20x20 map (8-connected, no corner cutting).
# Coordinates are MovingAI (x, y): x = column, y = row from the top, 0-based.
#   agvplan fleet examples/fleet/classic_4agvs.yaml --json schedule.json --gif fleet.gif
map: classic
connectivity: 8
agvs:
  - id: a
    start: [0, 1]
    goals: [[18, 19]]
  - id: b
    start: [17, 18]
    goals: [[0, 3]]
  - id: c
    start: [0, 19]
    goals: [[19, 0]]
  - id: d
    start: [19, 10]
    release: 3
    goals: [[0, 10]]
