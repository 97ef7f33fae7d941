# SAC: defaults in rlctl/schema/train.py (SacSpec).
defaults: [sac_schema, _self_]
