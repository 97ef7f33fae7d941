# `rlctl reproduce [quick=true]`: every table of the paper with our parameters, the shipped
# full-action policy as CONT. RL, its grid as DISCRETE RL, and the optimal reference.
defaults:
  - reproduce_schema
  - env: default
  - control: default
  - safeguards: default
  - reward: default
  - supervisor: default
  - grid_spec@discretization: default
  - scenario@scenario.train: train
  - scenario@scenario.catch_up: catch_up
  - scenario@scenario.close_up: close_up
  - scenario@scenario.spawn_ahead: spawn_ahead
  - scenario@scenario.full_trajectory: full_trajectory
  - scenario@scenario.out_of_domain: out_of_domain
  - _self_

policy: experiments/policies/sac_full_action.pt
safeguarded_policy: experiments/policies/sac_heading_safeguards.pt
episodes: 500
worst_case_episodes: 2000
quick: false
out: null
seed: 0
progress: true

hydra:
  job:
    name: reproduce
    chdir: false
  run:
    dir: outputs/reproduce/${now:%Y-%m-%d_%H-%M-%S}
