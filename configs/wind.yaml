# Experiments in wind (issue 11): one and two targets at 500 m, a steady wind of 0, 4, 8 and
# 12 m/s from a direction drawn per seed (scenario.wind_from_deg: random, from the run's own
# generator), robust mode. Planners:
#   nbo, wind-aware, ratios 1:0 and 1:20 (the paper's ends)
#   nbo unaware of wind (planner.wind_aware: false, ratio 1:0): the ablation
#   lead_pursuit and vector_field, steering the ground track (guidance/planner/baselines.py)
# 2 x 4 x 5 = 40 configurations, 8,000 runs at 200 runs each; run i uses seed i everywhere,
# so at one wind speed every planner meets the same wind direction and targets.
#   guidance experiment configs/wind.yaml --db results.sqlite --report docs/results
name: wind
description: NBO in wind, aware and unaware, against two baselines; robust mode.
runs: 200
base:
  mode: robust
  scenario:
    duration_s: 400.0
    altitude_m: 500.0
    wind_from_deg: random
  planner:
    lambda1: 1.0
axes:
  scenario.n_targets: [1, 2]
  scenario.wind_speed_m_s: [0, 4, 8, 12]
grids:
  - planner.kind: [nbo]
    planner.lambda2: [0, 20]
    planner.wind_aware: [true]
  - planner.kind: [nbo]
    planner.lambda2: [0]
    planner.wind_aware: [false]
  - planner.kind: [lead_pursuit, vector_field]
    planner.lambda2: [0]
