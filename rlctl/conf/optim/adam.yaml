defaults: [optim_schema, _self_]
lr: 0.0003
weight_decay: 0.0
