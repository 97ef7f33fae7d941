# PPO: defaults in rlctl/schema/train.py (PpoSpec).
defaults: [ppo_schema, _self_]
