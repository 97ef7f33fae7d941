# `rlctl discretize policy=PATH`: the lookup grid that replaces the network (DISCRETE RL),
# then the exhaustive verification of the grid with safeguards.
defaults:
  - discretize_schema
  - grid_spec@grid: default
  - _self_

policy: null
out: null

hydra:
  job:
    name: discretize
    chdir: false
  run:
    dir: outputs/discretize/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: outputs/multirun/discretize/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
