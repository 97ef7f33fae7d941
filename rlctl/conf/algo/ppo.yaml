defaults: [algo_schema, _self_]
name: ppo
gamma: 0.99
clip_epsilon: 0.2
gae_lambda: 0.95
ppo_epochs: 4
batch_size: 1024
entropy_coef: 0.001
