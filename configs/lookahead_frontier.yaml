# mode: lookahead (issue 12): how far the burn ratio alone moves one-target lookahead along
# the fuel / error frontier, up to ratios where fuel outweighs everything but the WTP, beside
# the two most frugal baselines that track (lead pursuit, greedy worst track), on the same
# seeds (run i uses seed i everywhere). Its question: is there a ratio at which lookahead
# spends no more than they do with no more median error? (FINDINGS, section 5.3)
# 3 x (6 + 2) = 24 configurations; --runs sets how many seeds.
#   guidance experiment configs/lookahead_frontier.yaml --runs 100 --db frontier.sqlite
name: lookahead_frontier
description: Lookahead's fuel / error frontier over the burn ratio against the two most frugal tracking baselines, one target.
runs: 100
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
    planner.lambda2: [400, 1000, 3000, 10000, 30000, 100000]
  - mode: [robust]
    planner.kind: [lead_pursuit, greedy_worst]
    planner.lambda2: [0]
