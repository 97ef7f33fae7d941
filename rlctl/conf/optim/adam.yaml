defaults: [optim_schema, _self_]
