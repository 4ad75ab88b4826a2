# Head-on: a cart comes down the x = 19 column of the classic map against the AGV.
name: head-on-corridor
builtin: classic
agv: {start: [0, 1], goal: [18, 19]}
planner: {algorithm: iaca-adpa, seed: 0, params: {ants: 30, iterations: 30}, replan: planner}
window: {radius: 3}
obstacles:
  - {id: cart, start: [19, 18], velocity: [0, -1], appear: 34}
