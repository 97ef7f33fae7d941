# logger=mlflow: train.csv mirrored to TorchRL's mlflow logger (pip install -e '.[mlflow]')
defaults: [logger_schema, _self_]
backend: mlflow
