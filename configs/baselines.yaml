# The baselines on the paper's scenarios: the same altitudes, targets and seeds as
# configs/paper.yaml and configs/robust.yaml (run i uses seed i everywhere), in robust mode
# (the tracker takes negative information; the baselines' steering never
# uses the cost). Planners (guidance/planner/baselines.py, guidance/planner/baseline.py):
#   slsqp           the fmincon-like gradient planner on the cost of eq. 6 (ratio 1:0)
#   lead_pursuit    toward the tracks' centroid predicted 4 s ahead
#   vector_field    Lawrence's Lyapunov vector field, standoff orbit about the centroid
#   greedy_worst    toward the track with the largest covariance trace
#   straight_level  wings level at 16 m/s: the energy floor (10.93 Wh over 400 s)
# 2 x 3 x 5 = 30 configurations, 15,000 runs at 500 runs each.
#   guidance experiment configs/baselines.yaml --db results.sqlite --report docs/results
name: baselines
description: Baseline planners on the paper's scenarios, robust mode.
runs: 500
base:
  mode: robust
  scenario:
    duration_s: 400.0
  planner:
    lambda1: 1.0
    lambda2: 0.0                 # only slsqp reads the cost; the ratio of its paper's 1:0
axes:
  scenario.n_targets: [1, 2]
  scenario.altitude_m: [200, 500, 1000]
  planner.kind: [slsqp, lead_pursuit, vector_field, greedy_worst, straight_level]
