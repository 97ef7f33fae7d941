# `rlctl export-c grid=PATH`: the discretized policy as a self-contained C header.
defaults:
  - export_c_schema
  - library@hydra: run_dirs
  - _self_

hydra:
  job:
    name: export_c
