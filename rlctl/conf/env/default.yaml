# Physics and batching of the simulator (README: "Simulator defaults").
defaults: [env_schema, _self_]
num_envs: 1024
swarm_speed: 140.0
v_min: 70.0
v_max: 200.0
a_max: 10.0
a_lat_max: 30.0
dt: 1.0
substeps: 5
compile: false
max_steps: 2000
distance_scale: 5000.0
