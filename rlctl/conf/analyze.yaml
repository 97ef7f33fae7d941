# `rlctl analyze policy=PATH` (a policy, run directory or grid file) or controller=NAME:
# local analysis over the discretized observation grid and the consistency checks.
defaults:
  - analyze_schema
  - grid_spec@grid: default
  - checks: default
  - env: default
  - control: default
  - safeguards: default
  - _self_

policy: null
controller: null
slices: [0.0]

hydra:
  job:
    name: analyze
    chdir: false
  run:
    dir: outputs/analyze/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: outputs/multirun/analyze/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
