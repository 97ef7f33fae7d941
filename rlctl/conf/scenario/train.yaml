# Training distribution (paper II.C.1): random spawn around the set position, random
# heading, random set position in the formation; the swarm flies trajectory *segments*
# only: a straight with a slight curve, or a single random turn.
defaults: [scenario_schema, _self_]
name: train
along: [-30000.0, 30000.0]
lateral: [0.0, 20000.0]
rel_heading: [-90.0, 90.0]
end_distance: 1500.0
max_steps: 1000
swarm:
  turns: [0, 1]
  first_straight: [0.0, 300.0]
