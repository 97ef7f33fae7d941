defaults: [control_schema, _self_]
gain: 0.01
cone_margin: 10.0
pursuit_lookahead: 10.0
pursuit_gain: 0.02
