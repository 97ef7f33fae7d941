defaults: [logger_schema, _self_]
