# Planner benchmark defaults (shelfpick bench planners).
n: [7, 10, 13, 16]
instances: 30
seed: 0
algorithms: [local, global, global-heuristic, optimal, vfh2019, graph2021]
time_quantile: 0.95
sim:                    # shelfpick bench sim
  n: [7, 10]
  instances: 30
  algorithms: [local, optimal]
