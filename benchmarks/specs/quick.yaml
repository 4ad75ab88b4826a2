# Quick sweep used by the tests and as a smoke run: >= 100 runs, 20-60 s with two workers.
#
# Paths: ${AGVPLAN_SHARED_DATA} is the shared data directory; when the variable is unset it
# defaults to the first shared/data directory above this file (../shared/data beside the
# checkout). Relative paths are relative to this file; builtin:NAME is a shipped 20x20 map.
#
#   agvplan bench benchmarks/specs/quick.yaml --out out/quick --workers 2
#   agvplan report out/quick
name: quick
description: every planner on three built-in 20x20 maps and two small MovingAI maps
maps:
  - builtin:classic
  - builtin:concave_trap
  - builtin:winsleo_walls
  - path: ${AGVPLAN_SHARED_DATA}/movingai/grid/dao/arena.map
    pairs:
      - {scen: auto, buckets: "2:13:3", per_bucket: 1}
  - path: ${AGVPLAN_SHARED_DATA}/movingai/grid/dao/den312d.map
    pairs:
      - {scen: auto, buckets: "2:30:8", per_bucket: 1}
pairs:                      # for the built-in maps
  - paper: true             # (1,19) -> (19,1) in paper coordinates = (0,1) -> (18,19)
  - {random: 2, seed: 0}
algorithms:
  - name: astar
  - name: taca
    params: {ants: 60, iterations: 120}
  - name: taca-classic
    params: {ants: 60, iterations: 120}
  - name: iaca
    params: {ants: 60, iterations: 120}
  - name: iaca-adpa
    params: {ants: 60, iterations: 120}
  - name: iaca-adpa+
    params: {ants: 60, iterations: 120}
seeds: 8
# No time_limit: these runs are bounded by their iteration budget, results stay independent of
# machine speed, and the colony engine's per-ant clock check (active only with a time limit)
# made 20x20 runs about 3x slower at the time of writing.
