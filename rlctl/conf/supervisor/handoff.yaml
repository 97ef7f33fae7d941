# DISCRETE RL hands the last 1.5 km to PROPORTIONAL (its 1.5 km cells cannot settle on a
# 5 m join: experiments/results/closeup.md), and PROPORTIONAL flies out of bound as in
# `default`.
defaults: [supervisor_schema, _self_]
name: handoff
zones:
  - {name: final_approach, controller: proportional, bearing: [-180, 180], distance: [0, 1500]}
  - {name: domain, controller: rl, bearing: [-180, 180], distance: [1500, 28000]}
  - {name: out_of_bound, controller: proportional, bearing: [-180, 180], distance: [28000, null]}
