# `rlctl discretize policy=PATH`: the lookup grid that replaces the network (DISCRETE RL),
# then the exhaustive verification of the grid with safeguards.
defaults:
  - discretize_schema
  - grid_spec@grid: default
  - library@hydra: run_dirs
  - _self_

hydra:
  job:
    name: discretize
