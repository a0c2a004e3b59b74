# Search budgets. A planner that reaches its budget reports "failed" with the reason; it never
# returns a partial or unchecked plan.
default_algo: optimal
optimal:
  max_nodes: 2000000
  time_limit_s: 60.0
  max_refusals: 12      # plans the feasibility hook (motion planning) may refuse before giving up
  max_orders: 24        # states searched for another removal order of a set the hook refused
global:
  max_nodes: 200000
  time_limit_s: 60.0
  max_orders: 24        # states searched for a removal order of a goal's set that the hook accepts
local:
  max_checks: 200000    # chain queries per decision before LocalSearch gives up
