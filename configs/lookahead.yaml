# mode: lookahead (issue 12, a first look): one target at the paper's three altitudes, the
# lookahead mode at burn ratios 1:0 to 1:1000 beside robust NBO at the paper's ends and the
# two cheapest baselines, lead pursuit and the vector-field orbit, on the same seeds (run i
# uses seed i everywhere). The tail adds 32 s of costed flight to the 12 s horizon, so a
# ratio weighs fuel about a quarter as much as the same ratio does in robust mode.
# 3 x (5 + 2 + 2) = 27 configurations; --runs sets how many seeds.
#   guidance experiment configs/lookahead.yaml --runs 100 --db lookahead.sqlite
name: lookahead
description: Lookahead mode against robust NBO and two baselines, one target.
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
    planner.lambda2: [0, 60, 150, 400, 1000]
  - mode: [robust]
    planner.lambda2: [0, 20]
  - mode: [robust]
    planner.kind: [lead_pursuit, vector_field]
    planner.lambda2: [0]
