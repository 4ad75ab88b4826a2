# The paper's protocol (SPEC 3): 20x20 maps, start (1,19) / goal (19,1) in paper coordinates
# (cells 21 and 399), K = 100 ants, 150 iterations, Q = 1, Theta = 10, alpha 1..4, beta 4..9,
# zeta0 = 0.9, R = 20 independent runs (seeds 0..19) per (algorithm, map). The classic map is the
# default environment and concave_trap the concave-obstacle experiment; no corner cutting.
#
#   agvplan bench benchmarks/specs/paper.yaml --out out/paper
#   agvplan report out/paper
name: paper
description: Liu 2021 section 6 protocol, every colony variant and the exact A* yardstick
maps:
  - builtin:classic
  - builtin:concave_trap
connectivity: 8
corner_cutting: false
pairs:
  - paper: true
# protocol: true takes the SPEC 3 values (ants, iterations, Q, Theta) from
# agvplan.protocol.PROTOCOL, the one place the protocol is written.
algorithms:
  - name: astar
  - name: taca                 # plain grid Ant System, fixed alpha, beta, zeta (SPEC 4)
    protocol: true
  - name: taca-classic         # the classic MATLAB grid-ACO settings (alpha 1, beta 7, zeta 0.7)
    protocol: true
  - name: iaca                 # 2-D adaptation of Wu et al. 2019 IACO (SPEC 5)
    protocol: true
  - name: iaca-adpa            # the paper's planner, literal preset (SPEC 6)
    protocol: true
    params: {zeta0: 0.9, alpha_min: 1.0, alpha_max: 4.0, beta_min: 4.0, beta_max: 9.0}
  - name: iaca-adpa+           # the improved, separately named variant (SPEC 11)
    protocol: true
seeds: 20
# No time_limit: the paper bounds a run by its 150 iterations (and results must not depend on
# machine speed). Add e.g. "time_limit: 120" to cap each colony run at 120 s.
