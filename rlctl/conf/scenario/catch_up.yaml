# The drone is behind its set position and must catch up (paper III.A, Fig. 4).
defaults: [scenario_schema, _self_]
name: catch_up
along: [-30000.0, -10000.0]
lateral: [0.0, 3000.0]
rel_heading: [-30.0, 30.0]
speed_tolerance: null  # the distance alone ends the test
end_distance: 1500.0
max_steps: 1500
swarm:
  turns: [0, 0]
