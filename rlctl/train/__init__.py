"""Training: SAC (and PPO) over the batched env, composed from YAML."""
