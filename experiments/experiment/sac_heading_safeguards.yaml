# @package _global_
# SAC, heading only; speed and direction safeguards on the action path (RL + safeguards).
# rlctl train experiment=sac_heading_safeguards
defaults:
  - override /variant: heading_safeguards
  - override /algo: sac
