# The discretized observation space (paper III.B): cells at multiples of the steps,
# [0, 0] = the set position. 41 x 41 x 72 cells with these values.
defaults: [grid_spec_schema, _self_]
x_max: 30000.0   # m, along-track half-width (the training domain reaches 30 km)
y_max: 30000.0   # m, cross-track half-width (training: 20 km; beyond it is out of domain)
dx: 1500.0       # m
dy: 1500.0       # m
dtheta: 5.0      # degrees, must divide 360
