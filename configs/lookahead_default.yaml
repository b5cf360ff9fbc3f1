# mode: lookahead at its default ratio (1:400, ring on) against the product's robust NBO and
# every baseline that tracks, on the same seeds (run i uses seed i everywhere), one and two
# targets at the paper's three altitudes, with the clairvoyant bound (lookahead's cost, true
# target positions) for two targets. The cells of "what it must show" for lookahead; their
# identities are those of configs/lookahead_vs_baselines.yaml and configs/two_targets.yaml,
# so one database serves all three files.
#   per altitude: 1 target 1 + 2 + 4 = 7, 2 targets 1 + 1 + 4 + 1 = 7; 3 x 14 = 42 configurations
#   guidance experiment configs/lookahead_default.yaml --db results.sqlite
name: lookahead_default
description: Lookahead at its default ratio against robust NBO, every baseline and the clairvoyant bound, one and two targets.
runs: 500
base:
  scenario:
    duration_s: 400.0
  planner:
    lambda1: 1.0
axes:
  scenario.altitude_m: [200, 500, 1000]
grids:
  - scenario.n_targets: [1, 2]
    mode: [lookahead]
    planner.lambda2: [400]
  - scenario.n_targets: [1, 2]
    mode: [robust]
    planner.lambda2: [0]
  - scenario.n_targets: [1]
    mode: [robust]
    planner.lambda2: [20]
  - scenario.n_targets: [1, 2]
    mode: [robust]
    planner.kind: [slsqp, lead_pursuit, vector_field, greedy_worst]
    planner.lambda2: [0]
  - scenario.n_targets: [2]
    mode: [lookahead]
    planner.kind: [clairvoyant]
    planner.lambda2: [400]
