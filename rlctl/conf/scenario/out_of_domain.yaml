# Lateral offsets beyond the training range (paper III.B: the flaw at y > 20 km).
defaults: [scenario_schema, _self_]
name: out_of_domain
along: [-10000.0, 10000.0]
lateral: [20000.0, 40000.0]
rel_heading: [-30.0, 30.0]
speed_tolerance: null  # the distance alone ends the test
end_distance: 1500.0
max_steps: 2000
max_distance: 120000.0
swarm:
  turns: [0, 0]
