# Moving-obstacle sweep (kind: dynamic): the scroll window with PSO local re-planning on 25
# generated scenarios of each kind (head-on, side, unreachable target, random) on the classic
# 20x20 map, plus the hand-written example scenarios, under three global planners and three run
# seeds.
#
#   agvplan bench benchmarks/specs/dynamic.yaml --out out/dynamic --workers 2
#   agvplan report out/dynamic                # per planner: reached, collision-free, extra length
#   agvplan bench export out/dynamic --csv
#
# Each run is agvplan.dynamic.simulate on one scenario. The generator fixes each scenario's
# planner seed (its global path P, on which the obstacles are timed); `algorithms` replaces the
# global planner (and re-planner), `seeds` is the simulation's run seed (PSO, re-planning).
# The trajectory.json document of every run is kept in the store (column `trajectory`).
name: dynamic
description: head-on / side / unreachable / random scenarios on the classic map
kind: dynamic
scenarios:
  - generate: {kind: head-on, count: 25, seed: 0, map: builtin:classic}
  - generate: {kind: side, count: 25, seed: 1, map: builtin:classic}
  - generate: {kind: unreachable, count: 25, seed: 2, map: builtin:classic}
  - generate: {kind: random, count: 25, seed: 3, map: builtin:classic}
  - ../../examples/scenarios/*.yaml
algorithms:
  - {name: iaca-adpa, params: {ants: 30, iterations: 30}}     # the generator's planner
  - {name: iaca-adpa, label: iaca-adpa-small, params: {ants: 10, iterations: 10}}
  - {name: astar}
seeds: 3
time_limit: 30
