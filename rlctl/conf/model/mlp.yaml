defaults: [model_schema, _self_]
hidden: [128, 128]
activation: relu
