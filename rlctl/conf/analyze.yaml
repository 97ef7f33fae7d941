# `rlctl analyze policy=PATH` (a policy, run directory or grid file) or controller=NAME:
# local analysis over the discretized observation grid and the consistency checks.
defaults:
  - analyze_schema
  - grid_spec@grid: default
  - checks: default
  - env: default
  - control: default
  - safeguards: default
  - library@hydra: run_dirs
  - _self_

hydra:
  job:
    name: analyze
