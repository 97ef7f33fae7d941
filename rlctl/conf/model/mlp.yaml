# The actor/critic MLPs: rlctl/schema/train.py (ModelSpec).
defaults: [model_schema, _self_]
