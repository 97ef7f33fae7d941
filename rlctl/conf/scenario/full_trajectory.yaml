# Generalization test (paper III.C): the swarm chains several random turns and straights,
# never seen whole in training (train flies single segments).
defaults: [scenario_schema, _self_]
name: full_trajectory
along: [-20000.0, 20000.0]
lateral: [0.0, 15000.0]
rel_heading: [-90.0, 90.0]
speed_tolerance: null  # the distance alone ends the test
end_distance: 1500.0
max_steps: 2000
swarm:
  turns: [3, 6]
  first_straight: [0.0, 60.0]
  straight: [30.0, 120.0]
