# The discretized observation space (paper III.B): rlctl/schema/grid.py (GridSpec);
# 41 x 41 x 72 cells at the defaults, [0, 0] = the set position.
defaults: [grid_spec_schema, _self_]
