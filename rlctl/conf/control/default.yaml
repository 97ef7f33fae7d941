# The hand-written laws: defaults in rlctl/schema/control.py (ControlSpec).
defaults: [control_schema, _self_]
