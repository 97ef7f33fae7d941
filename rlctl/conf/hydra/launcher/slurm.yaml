# One SLURM job per sweep job through Submitit (pip install hydra-submitit-launcher):
#   rlctl train -m hydra/launcher=slurm hydra.launcher.partition=gpu experiment=...,... seed=0,1,2
# Training is update-bound: give each job the cores its collector and updates use.
defaults:
  - submitit_slurm

timeout_min: 180
nodes: 1
tasks_per_node: 1
cpus_per_task: 8
mem_gb: 16
gpus_per_node: 0
partition: null
array_parallelism: 64
