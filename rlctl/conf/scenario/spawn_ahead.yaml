# The drone is ahead of its set position: it must lose ground without ever flying against
# the swarm (paper III.A, Fig. 5). Breaking d_swarm . d_drone >= 0 is the easy way out.
defaults: [scenario_schema, _self_]
name: spawn_ahead
along: [10000.0, 30000.0]
lateral: [0.0, 3000.0]
rel_heading: [-30.0, 30.0]
speed_tolerance: null  # the distance alone ends the test
end_distance: 1500.0
max_steps: 1500
swarm:
  turns: [0, 0]
