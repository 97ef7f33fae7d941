# logger=tensorboard: train.csv mirrored to TorchRL's tensorboard logger (pip install -e '.[tensorboard]')
defaults: [logger_schema, _self_]
backend: tensorboard
