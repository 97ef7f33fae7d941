# Periodic and final evaluation of training: rlctl/schema/train.py (TrainEvalSpec).
defaults: [train_eval_schema, _self_]
