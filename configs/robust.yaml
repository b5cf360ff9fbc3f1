# The paper's Monte Carlo grid (section VII) in `robust` mode (the product's default before
# lookahead):
# one target at 200, 500 and 1000 m with burn ratios lambda1:lambda2 = 1:0, 1:1, 1:5, 1:10,
# 1:15 and 1:20; two targets at the same altitudes with 1:0 to 1:15. 500 runs of 400 s per
# configuration: 33 configurations, 16,500 runs. Run i of every configuration uses seed i,
# so the configurations fly the same scenarios.
#   guidance experiment configs/robust.yaml --db results.sqlite --report docs/results
# Every other key is the default (configs/default.yaml, with the reasons); a configuration's
# identity is the hash of its whole resolved configuration, so editing any key here or there
# starts fresh rows instead of reusing these.
name: robust
description: The paper's grid in robust mode (expected detection in the planner, negative information in the tracker).
runs: 500                        # paper VII: 500 Monte Carlo runs per configuration
base:
  mode: robust                   # SPEC "Two modes": p_vis in the planner, negative information in the tracker
  scenario:
    duration_s: 400.0            # paper VII: 400 s per run
  planner:
    kind: nbo
    lambda1: 1.0                 # paper VII: ratios are written lambda1:lambda2 with lambda1 = 1
axes:
  scenario.altitude_m: [200, 500, 1000]          # paper VII: three altitudes
grids:
  - scenario.n_targets: [1]
    planner.lambda2: [0, 1, 5, 10, 15, 20]       # paper VII: 1:20 for one target only
  - scenario.n_targets: [2]
    planner.lambda2: [0, 1, 5, 10, 15]
