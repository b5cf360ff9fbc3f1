# Past the paper's ratios: the robust grid's scenarios at lambda1:lambda2 = 1:40, 1:80 and
# 1:160, one and two targets, 200 runs each (18 configurations, 3,600 runs, ~10 min on two
# cores). The paper stops at 1:20 (1:15 with two targets); this sweep asks whether a larger
# fuel weight makes NBO as frugal as the baselines of configs/baselines.yaml. Its rows share
# the robust grid's report family (every other key is the same), so the report's tables gain
# the rows 1:40 to 1:160 and its baseline check considers them.
#   guidance experiment configs/robust_beyond.yaml --db results.sqlite --report docs/results
name: robust_beyond
description: Robust mode past the paper's burn ratios (1:40 to 1:160), one and two targets.
runs: 200
base:
  mode: robust
  scenario:
    duration_s: 400.0
  planner:
    kind: nbo
    lambda1: 1.0
axes:
  scenario.n_targets: [1, 2]
  scenario.altitude_m: [200, 500, 1000]
  planner.lambda2: [40, 80, 160]
