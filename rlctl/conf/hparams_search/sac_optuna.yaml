# @package _global_
# Optuna search over SAC hyperparameters; the objective is the value `rlctl train` returns:
# the final spawn-ahead approach speed of the trained policy (NaN for a failed trial).
#   rlctl train -m hparams_search=sac_optuna experiment=sac_heading_safeguards
defaults:
  - override /hydra/sweeper: optuna
  - override /hydra/sweeper/sampler: tpe

hydra:
  sweeper:
    direction: maximize
    study_name: sac_spawn_ahead
    storage: null
    n_trials: 20
    n_jobs: 1
    sampler:
      seed: 0
    params:
      algo.alpha_init: interval(0.05, 1.0)
      algo.utd_ratio: choice(0.05, 0.1, 0.2)
      algo.batch_size: choice(128, 256, 512)
      optim.lr: tag(log, interval(1e-4, 1e-3))
