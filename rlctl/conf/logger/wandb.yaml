# logger=wandb: train.csv mirrored to TorchRL's wandb logger (pip install -e '.[wandb]')
defaults: [logger_schema, _self_]
backend: wandb
