defaults: [algo_schema, _self_]
name: sac
gamma: 0.99
tau: 0.005
alpha_init: 1.0
batch_size: 256
utd_ratio: 0.05
target_entropy: null   # -dim(action)
