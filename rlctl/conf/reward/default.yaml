# Reward terms: defaults in rlctl/schema/env.py (RewardSpec).
defaults: [reward_schema, _self_]
