# @package hydra
# Where every command writes: outputs/<command>/<date_time>, multiruns one job per folder,
# and sweep.md (each job's overrides and status) after a multirun.
job:
  chdir: false
run:
  dir: outputs/${hydra.job.name}/${now:%Y-%m-%d_%H-%M-%S}
sweep:
  dir: outputs/multirun/${hydra.job.name}/${now:%Y-%m-%d_%H-%M-%S}
  subdir: ${hydra.job.num}
callbacks:
  sweep_report:
    _target_: rlctl.apps.sweep.SweepReport
