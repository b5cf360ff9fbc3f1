# A smoke sweep: the paper's grid in miniature, for tests and for checking an install.
# 40 s runs (10 plans), 2 altitudes x 2 burn ratios with one target, plus one two-target
# configuration: 5 configurations x 3 runs, a few seconds on one core.
#   guidance experiment configs/smoke.yaml --db smoke.sqlite --report smoke/
name: smoke
runs: 3
base:
  mode: robust
  scenario:
    duration_s: 40.0
grids:
  - scenario.n_targets: [1]
    scenario.altitude_m: [200, 500]
    planner.lambda2: [0, 20]
extra:
  - {scenario.n_targets: 2, scenario.altitude_m: 500, planner.lambda2: 0}
