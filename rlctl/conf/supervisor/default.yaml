# Allocation map for the `supervised` controller (our measurements): DISCRETE RL inside the
# policy's domain (28 km), PROPORTIONAL out of bound. The zones are the dataclass default,
# rlctl/schema/supervisor.py (default_zones). A zone's bearing is that of the drone seen
# from its set position, swarm frame (0 = drone ahead, 90 = on its left, +-180 = behind),
# degrees; its distance in metres, null = infinity.
defaults: [supervisor_schema, _self_]
