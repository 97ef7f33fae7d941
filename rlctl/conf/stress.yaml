# `rlctl stress`: every controller of `rlctl eval` flown at each level of each disturbance
# (the realism options of docs/methods.md), the same episodes at every level.
defaults:
  - stress_schema
  - env: default
  - control: default
  - safeguards: default
  - reward: default
  - supervisor: default
  - library@_global_: scenarios
  - library@hydra: run_dirs
  - _self_

# full_trajectory and turning spawn where a rolling drone cannot stay compliant (the
# validator says so): stress them with narrower spawns, scenario.NAME.rel_heading.
scenarios: [catch_up, close_up, spawn_ahead, out_of_domain]
controllers: [rl, proportional, proportional+safeguards, pursuit, intercept, intercept+safeguards, random+safeguards, reference]
policy: experiments/policies/sac_heading_safeguards.pt
device: cpu
record:
  episodes: 0

disturbances: [roll_rate, wind_speed, gust_sigma, action_delay, position_noise, heading_noise, fix_interval]
levels:
  roll_rate: [null, 180, 60, 20]  # deg/s; null: the point model turns at once
  a_brake: [null, 3, 1.3]  # m/s^2; null: brakes at a_max (not in the default disturbances)
  wind_speed: [0, 10, 20, 30]  # m/s, constant
  gust_sigma: [0, 2.2, 7.2]  # m/s, Dryden-like gusts
  gust_length: [533.4]  # m
  action_delay: [0, 1, 3, 5]  # control steps
  position_noise: [0, 5, 50]  # m per axis
  heading_noise: [0, 1, 5]  # deg
  fix_interval: [1, 5, 20]  # control steps between fixes

hydra:
  job:
    name: stress
