# `rlctl eval`: batched evaluation of controllers on benchmark scenarios.
defaults:
  - eval_schema
  - env: default
  - control: default
  - safeguards: default
  - reward: default
  - supervisor: default
  - library@_global_: scenarios
  - library@hydra: run_dirs
  - _self_

scenarios: [catch_up, close_up, spawn_ahead, full_trajectory, turning, out_of_domain]
controllers: [proportional, proportional+safeguards, proportional_paper, pursuit, random+safeguards]

hydra:
  job:
    name: eval
