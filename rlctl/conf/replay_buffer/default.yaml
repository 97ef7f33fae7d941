defaults: [replay_buffer_schema, _self_]
