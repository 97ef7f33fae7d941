# `rlctl export-c grid=PATH`: the discretized policy as a self-contained C header.
defaults:
  - export_c_schema
  - _self_

grid: null
out: null
prefix: rlctl_grid

hydra:
  job:
    name: export_c
    chdir: false
  run:
    dir: outputs/export_c/${now:%Y-%m-%d_%H-%M-%S}
