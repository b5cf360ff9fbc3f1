# mode: lookahead (issue 12) against every baseline on the same seeds (run i uses seed i
# everywhere), one target at the paper's three altitudes: lookahead at the two ratios the
# first look favoured (1:400, 1:1000), robust NBO at 1:20, and the four baselines of
# configs/baselines.yaml that track (SLSQP on the paper's 1:0 cost, lead pursuit, the
# vector-field orbit, greedy worst track). 3 x (2 + 1 + 4) = 21 configurations.
#   guidance experiment configs/lookahead_vs_baselines.yaml --runs 100 --db la_vs.sqlite
name: lookahead_vs_baselines
description: Lookahead mode against robust NBO and every baseline, one target.
runs: 500
base:
  scenario:
    duration_s: 400.0
    n_targets: 1
  planner:
    lambda1: 1.0
axes:
  scenario.altitude_m: [200, 500, 1000]
grids:
  - mode: [lookahead]
    planner.lambda2: [400, 1000]
  - mode: [robust]
    planner.lambda2: [20]
  - mode: [robust]
    planner.kind: [slsqp, lead_pursuit, vector_field, greedy_worst]
    planner.lambda2: [0]
