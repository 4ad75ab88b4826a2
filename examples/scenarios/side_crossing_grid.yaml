# Side collision on an inline 0/1 grid: the AGV waits while the walker crosses its row.
name: side-crossing
grid:
  - "000000000000"
  - "000000000000"
  - "000000000000"
  - "000000000000"
  - "000000000000"
  - "000000000000"
  - "000000000000"
agv: {start: [0, 3], goal: [11, 3]}
planner: {algorithm: iaca-adpa, seed: 0, params: {ants: 20, iterations: 20}}
obstacles:
  - {id: walker, start: [5, 0], velocity: [0, 1], appear: 1}
