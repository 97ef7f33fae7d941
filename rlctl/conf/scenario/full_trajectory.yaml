# Generalization test (paper III.C): spawned as in training, but the swarm chains several
# random turns and straights, never seen whole in training (train flies single segments).
# Short straights and turns from the first seconds: >= 90 % of episodes see at least two
# turns before the drone joins, even for the fastest controller
# (experiments/results/scenarios.md).
defaults: [scenario_schema, _self_]
name: full_trajectory
along: [-30000.0, 30000.0]
lateral: [0.0, 20000.0]
rel_heading: [-90.0, 90.0]
speed_tolerance: null  # the distance alone ends the test
end_distance: 1500.0
max_steps: 2000
swarm:
  turns: [6, 14]
  first_straight: [0.0, 5.0]
  straight: [5.0, 20.0]
  turn_radius: [5500.0, 9000.0]
  turn_angle: [15.0, 60.0]
