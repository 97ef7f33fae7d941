# `rlctl train`: SAC over the batched env; every group maps to one builder.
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
  - scenario@scenario.train: train
  - scenario@scenario.catch_up: catch_up
  - scenario@scenario.close_up: close_up
  - scenario@scenario.spawn_ahead: spawn_ahead
  - scenario@scenario.full_trajectory: full_trajectory
  - scenario@scenario.out_of_domain: out_of_domain
  - _self_
  - optional experiment: null
  - optional hparams_search: null

seed: 0
checkpoint_interval: 20000
resume: null

hydra:
  job:
    name: train
    chdir: false
  run:
    dir: outputs/train/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: outputs/multirun/train/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  callbacks:
    sweep_report:
      _target_: rlctl.sweep.SweepReport
