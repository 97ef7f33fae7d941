defaults: [collector_schema, _self_]
num_envs: 64
frames_per_batch: 1024
total_frames: 200000
init_random_frames: 5000
workers: 1          # > 1: torchrl MultiSyncCollector processes, num_envs split evenly
