# `rlctl reproduce [--quick]`: every table of the paper with our parameters, the shipped
# full-action policy as CONT. RL, its grid as DISCRETE RL, and the optimal reference.
defaults:
  - reproduce_schema
  - env: default
  - control: default
  - safeguards: default
  - reward: default
  - supervisor: default
  - grid_spec@discretization: default
  - library@_global_: scenarios
  - library@hydra: run_dirs
  - _self_

hydra:
  job:
    name: reproduce
