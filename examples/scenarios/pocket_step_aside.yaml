# A one-cell corridor with a side pocket: the AGV steps aside into (3, 0) to let the cart pass.
name: pocket-step-aside
grid:
  - "1110111111"
  - "0000000000"
  - "1111111111"
agv: {start: [1, 1], goal: [9, 1]}
planner: {algorithm: iaca-adpa, seed: 0, params: {ants: 20, iterations: 20}}
obstacles:
  - {id: cart, start: [9, 1], velocity: [-1, 0], appear: 0}
