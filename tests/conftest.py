import sys
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir

import rlctl
from rlctl.config import register_schemas, to_eval_config

CONF_DIR = str(Path(rlctl.__file__).parent / "conf")
ROOT = Path(__file__).resolve().parents[1]
RLCTL = str(Path(sys.executable).parent / "rlctl")  # the console script of this venv
register_schemas()
torch.set_num_threads(2)


def compose_raw(overrides=()):
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        return compose("eval", overrides=list(overrides))


def eval_config(*overrides):
    """A validated EvalConfig from the shipped YAML plus overrides (progress bar off)."""
    return to_eval_config(compose_raw(["progress=false", *overrides]))


@pytest.fixture
def cfg():
    return eval_config()
