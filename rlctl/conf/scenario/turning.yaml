# The swarm turns near the tightest radius the drone can follow (beyond the paper): with
# 300 m formation offsets the bound is swarm_speed * v_max / a_lat_max = 933 m (default
# physics); turns of 950-1200 m, left and right in a row.
defaults: [scenario_schema, _self_]
name: turning
along: [-10000.0, 10000.0]
lateral: [0.0, 10000.0]
rel_heading: [-90.0, 90.0]
offset_max: 300.0
speed_tolerance: null  # the distance alone ends the test
end_distance: 1500.0
max_steps: 2000
swarm:
  turns: [4, 8]
  first_straight: [0.0, 10.0]
  straight: [5.0, 20.0]
  turn_radius: [950.0, 1200.0]
  turn_angle: [60.0, 180.0]
