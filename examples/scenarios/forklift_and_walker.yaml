# A forklift crossing the classic map top to bottom and a walker on a short fixed route.
# Run:  agvplan simulate examples/scenarios/*.yaml --out runs --gif
name: forklift-and-walker
description: the issue's example on the paper's map, start (1, 19) and goal (19, 1) in paper coordinates
builtin: classic
connectivity: 8
agv: {start: [0, 1], goal: [18, 19]}
planner: {algorithm: iaca-adpa, seed: 0, params: {ants: 30, iterations: 30}}
window: {radius: 3}
obstacles:
  - {id: forklift, start: [10, 3], velocity: [0, 1], appear: 2}
  - {id: walker, waypoints: [[5, 8], [6, 8], [7, 8]], appear: 6}
