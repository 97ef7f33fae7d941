# The network outputs the heading only; the speed safeguard sets the speed and the
# direction safeguard overrides (paper III.B.c, "RL + safeguards").
defaults: [variant_schema, _self_]
name: heading_safeguards
heading_only: true
safeguards: true
