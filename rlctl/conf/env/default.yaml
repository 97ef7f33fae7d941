# Physics of the simulator: every default is in rlctl/schema/env.py (EnvSpec).
defaults: [env_schema, _self_]
