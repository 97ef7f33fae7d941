# Precision: start within 1500 m of the set position, end within 5 m of it.
defaults: [scenario_schema, _self_]
name: close_up
along: [-1000.0, 1000.0]
lateral: [0.0, 1000.0]
rel_heading: [-30.0, 30.0]
speed_tolerance: null  # the distance alone ends the test
end_distance: 5.0
max_steps: 2000
swarm:
  turns: [0, 0]
