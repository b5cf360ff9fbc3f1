# Two targets (issue 12): lookahead at 1:400 with and without the ring acquisition
# (tracker.ring_components) and at 1:0 with it, robust NBO at the paper's 1:0 and at 1:20,
# the four baselines that track, and the clairvoyant planner (NBO on the true target
# states: what NBO's cost and horizon reach knowing the truth) on robust's and lookahead's
# costs; the paper's three altitudes, the same seeds everywhere (run i uses seed i).
# The geometric limit: python -m guidance.experiment.bound configs/two_targets.yaml.
# 3 x (3 + 2 + 4 + 2) = 33 configurations; --runs sets how many seeds.
#   guidance experiment configs/two_targets.yaml --runs 100 --db two_targets.sqlite
name: two_targets
description: Two targets; lookahead with its ring against robust, the baselines and the clairvoyant bound.
runs: 500
base:
  scenario:
    duration_s: 400.0
    n_targets: 2
  planner:
    lambda1: 1.0
axes:
  scenario.altitude_m: [200, 500, 1000]
grids:
  - mode: [lookahead]
    planner.lambda2: [400]
    tracker.ring_components: [0, 8]
  - mode: [lookahead]
    planner.lambda2: [0]
    tracker.ring_components: [8]
  - mode: [robust]
    planner.lambda2: [0, 20]
  - mode: [robust]
    planner.kind: [slsqp, lead_pursuit, vector_field, greedy_worst]
    planner.lambda2: [0]
  - mode: [robust]
    planner.kind: [clairvoyant]
    planner.lambda2: [0]
  - mode: [lookahead]
    planner.kind: [clairvoyant]
    planner.lambda2: [400]
