# `rlctl eval`: batched evaluation of controllers on benchmark scenarios.
defaults:
  - eval_schema
  - env: default
  - control: default
  - safeguards: default
  - reward: default
  - supervisor: default
  - scenario@scenario.train: train
  - scenario@scenario.catch_up: catch_up
  - scenario@scenario.close_up: close_up
  - scenario@scenario.spawn_ahead: spawn_ahead
  - scenario@scenario.full_trajectory: full_trajectory
  - scenario@scenario.out_of_domain: out_of_domain
  - _self_

scenarios: [catch_up, close_up, spawn_ahead, full_trajectory, out_of_domain]
controllers: [proportional, pursuit, random+safeguards]
episodes: 500
seed: 0
zigzag_threshold: 5.0
record:
  episodes: 2
progress: true

hydra:
  job:
    name: eval
    chdir: false
  run:
    dir: outputs/eval/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: outputs/multirun/eval/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
