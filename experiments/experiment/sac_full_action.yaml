# @package _global_
# SAC, the network outputs heading and speed (the paper's CONT. RL); nothing filters it.
# rlctl train experiment=sac_full_action
defaults:
  - override /variant: full_action
  - override /algo: sac

reward:
  closing_weight: 1.0   # pay the distance closed each step: one decision shows at once
algo:
  alpha_init: 0.2
  utd_ratio: 0.1
collector:
  total_frames: 300000
eval:
  scenarios: [spawn_ahead]
