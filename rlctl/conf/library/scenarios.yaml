# @package _global_
# The scenario library every command composes: `scenarios=[...]` picks from it, and
# `scenario.<name>.<key>=...` changes one entry.
defaults:
  - /scenario@scenario.train: train
  - /scenario@scenario.catch_up: catch_up
  - /scenario@scenario.close_up: close_up
  - /scenario@scenario.spawn_ahead: spawn_ahead
  - /scenario@scenario.full_trajectory: full_trajectory
  - /scenario@scenario.out_of_domain: out_of_domain
  - /scenario@scenario.turning: turning
