# Sweep jobs as Ray tasks on an existing cluster (pip install hydra-ray-launcher):
#   rlctl train -m hydra/launcher=ray hydra.launcher.ray.init.address=auto experiment=... seed=0,1,2
# Written out rather than `defaults: [ray]` so it composes without the plugin installed.
_target_: hydra_plugins.hydra_ray_launcher.ray_launcher.RayLauncher
ray:
  init:
    address: null
    # the plugin (1.2.2) defaults it to 75 MB, which Ray >= 2.x refuses when joining a cluster
    object_store_memory: null
  remote:
    num_cpus: 8
    num_gpus: 0
