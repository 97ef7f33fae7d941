# Allocation map for the `supervised` controller (our measurements): DISCRETE RL inside the
# policy's domain, where it beat PROPORTIONAL on every scenario; PROPORTIONAL out of bound.
# bearing: of the drone seen from its set position, swarm frame (0 = drone ahead, 90 = on
# its left, +-180 = behind), degrees; distance: metres, null = infinity.
defaults: [supervisor_schema, _self_]
name: default
zones:
  - {name: domain, controller: rl, bearing: [-180, 180], distance: [0, 28000]}
  - {name: out_of_bound, controller: proportional, bearing: [-180, 180], distance: [28000, null]}
