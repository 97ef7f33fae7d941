# Thresholds of the automatic consistency checks (rlctl analyze).
defaults: [checks_schema, _self_]
symmetry_heading_deg: 10.0
symmetry_speed: 10.0
jump_heading_deg: 90.0
jump_speed_fraction: 0.5
min_closing: 1.0
min_distance: 1500.0
