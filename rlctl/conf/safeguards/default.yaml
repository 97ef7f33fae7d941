defaults: [safeguards_schema, _self_]
direction: true
speed: true
convergence: true
margin: 10.0
speed_band: 500.0
handoff_distance: 1500.0
progress_ratio: 0.5
