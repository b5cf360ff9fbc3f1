# A variant a user would write to choose a burn ratio for one mission: one target at 500 m,
# robust mode, a finer sweep of lambda2 than the paper's (and past it), 100 runs each.
#   guidance experiment configs/one_altitude.yaml --db choose.sqlite --report choose/
name: one_altitude
description: Choosing a burn ratio for a 500 m, one-target mission (robust mode).
runs: 100
base:
  mode: robust
  scenario:
    n_targets: 1
    altitude_m: 500.0
axes:
  planner.lambda2: [0, 1, 2, 5, 10, 15, 20, 30, 40]
