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
  # Little exploration noise: half the heading range points against the swarm, so a noisy
  # weave near +-90 deg keeps paying the violation penalty and SAC settles for flying
  # straight (-2, the default, stayed at 56-68 m/s; -4 learns the weave, compliant).
  target_entropy: -4.0
collector:
  total_frames: 400000
eval:
  interval_frames: 25000
  scenarios: [spawn_ahead]
