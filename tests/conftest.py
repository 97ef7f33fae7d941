import os
import sys
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

import rlctl
from rlctl.evaluate.job import to_eval_config
from rlctl.schema.grid import GridSpec
from rlctl.schema.store import register_schemas

CONF_DIR = str(Path(rlctl.__file__).parent / "conf")
ROOT = Path(__file__).resolve().parents[1]
RLCTL = str(Path(sys.executable).parent / "rlctl")  # the console script of this venv
POLICY = ROOT / "experiments/policies/sac_heading_safeguards.pt"
"""The shipped heading-only policy: the subject of the grid and supervisor tests."""
COARSE = GridSpec(x_max=30000, y_max=30000, dx=3000, dy=3000, dtheta=15)
"""A grid small enough to discretize in a second."""
TINY_TRAIN = [
    "collector.num_envs=16",
    "collector.frames_per_batch=256",
    "collector.total_frames=1024",
    "collector.init_random_frames=256",
    "algo.batch_size=64",
    "model.hidden=[32,32]",
    "eval.interval_frames=512",
    "eval.episodes=4",
    "eval.scenarios=[spawn_ahead]",
    "eval.final_episodes=4",
    "eval.final_scenarios=[spawn_ahead]",
    "eval.final_controllers=[rl,proportional]",
    "checkpoint_interval=256",
    "scenario.spawn_ahead.max_steps=40",
    "scenario.train.max_steps=60",
    "progress=false",
]
"""``rlctl train`` overrides for a run of seconds."""
register_schemas()
# Under pytest-xdist each worker computes on one core. The CLI runs a test starts keep
# torch's default (every core): the worker waits on them, so its core is free. Measured
# here, 2 workers, xdist's own file order (most tests first): 1042 s of pytest; with the
# CLI runs on 1 thread and the slow files first, 1302 s; slow files first alone, 1393 s.
torch.set_num_threads(1 if os.environ.get("PYTEST_XDIST_WORKER") else 2)


def compose_raw(overrides=()):
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        return compose("eval", overrides=list(overrides))


def train_config(*overrides):
    """A ``TrainConfig`` from the shipped YAML plus overrides (not validated)."""
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        return OmegaConf.to_object(compose("train", overrides=["progress=false", *overrides]))


def eval_config(*overrides):
    """A validated EvalConfig from the shipped YAML plus overrides (progress bar off; one
    process unless ``workers=`` says otherwise: xdist already fills the cores)."""
    one = [] if any(o.startswith("workers=") for o in overrides) else ["workers=1"]
    return to_eval_config(compose_raw(["progress=false", *one, *overrides]))


@pytest.fixture
def cfg():
    return eval_config()


def blueprint_queries(rrd) -> list[list[str]]:
    """Every view's entity queries in the blueprint stored in a ``.rrd`` file."""
    from rerun.chunk import RrdReader

    reader = RrdReader(rrd)
    queries = []
    for chunk in reader.store(store=reader.blueprints()[0]).stream().to_chunks():
        if chunk.entity_path.endswith("/ViewContents"):
            batch = chunk.to_record_batch()
            for name in batch.schema.names:
                if name.endswith(":query"):
                    queries += batch.column(name).to_pylist()
    return queries


def comparable_rows(rows: list[dict]) -> list[dict]:
    """Metric rows with NaN as None, so that equal rows compare equal."""
    return [{k: None if v != v else v for k, v in r.items()} for r in rows]
