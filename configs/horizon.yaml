# Does a longer look-ahead buy energy? One target at 500 m, robust mode, the paper's 6-step
# (12 s) horizon against 10 and 15 steps (20 s, 30 s), at burn ratios from the paper's last
# (1:20) to well past it, 100 runs each (15 configurations; the 6-step rows at 1:20, 1:80 and
# 1:160 are the same configurations as configs/robust.yaml's and configs/robust_beyond.yaml's
# and are shared with them in one database).
#   guidance experiment configs/horizon.yaml --db results.sqlite --report docs/results
name: horizon
description: The paper's 12 s horizon against 20 s and 30 s, one target at 500 m, robust mode.
runs: 100
base:
  mode: robust
  scenario:
    n_targets: 1
    altitude_m: 500.0
    duration_s: 400.0
  planner:
    kind: nbo
    lambda1: 1.0
axes:
  planner.horizon_steps: [6, 10, 15]
  planner.lambda2: [20, 80, 160, 320, 640]
