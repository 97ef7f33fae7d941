# The paper's allocation (Fig. 6, 8, 9): RL in the cone ahead of the set position, where it
# wins by weaving; PROPORTIONAL on the sides, behind, and out of bound.
defaults: [supervisor_schema, _self_]
name: paper
zones:
  - {name: ahead, controller: rl, bearing: [-45, 45], distance: [0, 28000]}
  - {name: left, controller: proportional, bearing: [45, 180], distance: [0, 28000]}
  - {name: right_and_behind, controller: proportional, bearing: [-180, -45], distance: [0, 28000]}
  - {name: out_of_bound, controller: proportional, bearing: [-180, 180], distance: [28000, null]}
