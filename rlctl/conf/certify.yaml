# `rlctl certify policy=PATH`: sound bounds of the network over every cell of the analysis
# grid, each property proven / refuted (with a replayed counterexample) / unknown.
# Keys: rlctl/schema/certify.py (CertifyConfig).
defaults:
  - certify_schema
  - grid_spec@grid: default
  - library@hydra: run_dirs
  - _self_

hydra:
  job:
    name: certify
