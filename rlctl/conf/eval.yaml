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
controllers: [rl, proportional, proportional+safeguards, proportional_paper, pursuit, intercept, random+safeguards, reference]
# rl: the shipped heading-only policy (experiments/results/sac_heading_safeguards/README.md
# gives the command that trained it); policy=PATH evaluates another.
policy: experiments/policies/sac_heading_safeguards.pt
device: cpu  # cpu | cuda[:N] | auto: where the episodes are simulated

hydra:
  job:
    name: eval
