# @package _global_
# SAC, heading only; speed and direction safeguards on the action path (RL + safeguards).
# rlctl train experiment=sac_heading_safeguards
defaults:
  - override /variant: heading_safeguards
  - override /algo: sac

reward:
  closing_weight: 1.0   # pay the distance closed each step: one heading decision shows at once
algo:
  alpha_init: 0.2
  utd_ratio: 0.1
collector:
  total_frames: 300000
eval:
  scenarios: [spawn_ahead]
