# The safeguard rules: defaults in rlctl/schema/control.py (SafeguardSpec).
defaults: [safeguards_schema, _self_]
