defaults: [replay_buffer_schema, _self_]
size: 300000
