# `rlctl train`: SAC or PPO over the batched env; every group maps to one builder.
defaults:
  - train_schema
  - env: default
  - reward: default
  - control: default
  - safeguards: default
  - variant: full_action
  - algo: sac
  - model: mlp
  - collector: default
  - replay_buffer: default
  - optim: adam
  - logger: csv
  - train_eval@eval: default
  - library@_global_: scenarios
  - library@hydra: run_dirs
  - _self_
  - optional experiment: null
  - optional hparams_search: null

device: cpu  # cpu | cuda[:N] | auto: envs, networks, losses and replay buffer

hydra:
  job:
    name: train
