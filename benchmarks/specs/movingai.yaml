# The MovingAI grid maps in ${AGVPLAN_SHARED_DATA}/movingai/grid/ (= ../shared/data/movingai/grid
# beside the checkout): several buckets of each map's .scen (the optimal lengths are the truth
# for the gap), every colony and A*. The maze map has no .scen file: random reachable pairs.
# Large: thousands of colony runs on maps up to 530x481; run it on a cluster, e.g.
#
#   agvplan bench benchmarks/specs/movingai.yaml --out out/movingai --scheduler tcp://HOST:8786
name: movingai
description: MovingAI street/dao/bg512/room/random/maze maps, every planner
maps:
  - ${AGVPLAN_SHARED_DATA}/movingai/grid/bg512/*.map
  - ${AGVPLAN_SHARED_DATA}/movingai/grid/dao/*.map
  - ${AGVPLAN_SHARED_DATA}/movingai/grid/random/*.map
  - ${AGVPLAN_SHARED_DATA}/movingai/grid/room/*.map
  - ${AGVPLAN_SHARED_DATA}/movingai/grid/street/*.map
  - path: ${AGVPLAN_SHARED_DATA}/movingai/grid/maze/maze512-1-0.map
    pairs:
      - {random: 10, seed: 0}
pairs:
  # every 10th bucket from 0 (path lengths 0-4, 40-44, 80-84, ...), two rows of each
  - {scen: auto, buckets: "0:1000:10", per_bucket: 2}
algorithms:
  - name: astar
  - name: taca
    params: {ants: 50, iterations: 100}
  - name: taca-classic
    params: {ants: 50, iterations: 100}
  - name: iaca
    params: {ants: 50, iterations: 100}
  - name: iaca-adpa
    params: {ants: 50, iterations: 100}
  - name: iaca-adpa+
    params: {ants: 50, iterations: 100}
seeds: 5
time_limit: 60
batch_size: 5
