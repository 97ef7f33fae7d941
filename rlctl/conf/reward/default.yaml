defaults: [reward_schema, _self_]
distance_weight: 1.0
violation_penalty: 10.0
closing_weight: 0.0
