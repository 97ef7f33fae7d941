# @package _global_
# PPO (ClipPPOLoss + GAE), the network outputs heading and speed: the paper's comparison.
# rlctl train experiment=ppo_full_action
defaults:
  - override /variant: full_action
  - override /algo: ppo

reward:
  closing_weight: 1.0
algo:
  batch_size: 2048
  ppo_epochs: 4
collector:
  num_envs: 256
  frames_per_batch: 16384   # 64 steps of 256 envs
  total_frames: 2000000
  init_random_frames: 0
eval:
  interval_frames: 163840
  scenarios: [spawn_ahead]
