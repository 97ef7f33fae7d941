# The network outputs heading and speed; nothing filters it.
defaults: [variant_schema, _self_]
name: full_action
heading_only: false
safeguards: false
