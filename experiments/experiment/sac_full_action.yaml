# @package _global_
# SAC, the network outputs heading and speed (the paper's CONT. RL).
# rlctl train experiment=sac_full_action
defaults:
  - override /variant: full_action
  - override /algo: sac
