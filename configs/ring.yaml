# The ring acquisition (tracker.ring_components, issue 12) with one target: lookahead at
# 1:400 with one Gaussian per track and with the ring of 8, on the same seeds (run i uses
# seed i); configs/two_targets.yaml has the same pair with two targets.
# 3 x 2 = 6 configurations; --runs sets how many seeds.
#   guidance experiment configs/ring.yaml --runs 100 --db ring.sqlite
name: ring
description: Lookahead 1:400 with and without the ring, one target.
runs: 500
base:
  mode: lookahead
  scenario:
    duration_s: 400.0
    n_targets: 1
  planner:
    lambda1: 1.0
    lambda2: 400
axes:
  scenario.altitude_m: [200, 500, 1000]
grids:
  - tracker.ring_components: [0, 8]
