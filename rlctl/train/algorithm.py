"""What the training loop needs from an algorithm, and the ``algo.name`` -> class map.

One file per algorithm (``sac``, ``ppo``), each with its own spec in ``rlctl.schema.train``.
The loop knows only this protocol: it hands every collected batch to ``update`` and stores
``state_dict`` (plus the replay buffer through ``dump_buffer``) in each checkpoint.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

from tensordict import TensorDictBase

from rlctl.schema.train import TrainConfig
from rlctl.train.ppo import PpoAlgorithm
from rlctl.train.sac import SacAlgorithm

ALGORITHMS = {"sac": SacAlgorithm, "ppo": PpoAlgorithm}


class Algorithm(Protocol):
    """The update rule the loop drives: ``SacAlgorithm`` and ``PpoAlgorithm`` implement it."""

    metric_keys: list[str]
    """The losses and statistics ``update`` returns, in train.csv's column order."""
    init_random_frames: int
    """Frames the collector gathers with random actions before the policy acts."""

    def update(self, data: TensorDictBase, frames: int) -> tuple[int, dict[str, float]]:
        """Learn from one collected batch; ``frames`` collected so far. (updates, means)."""
        ...

    def state_dict(self) -> dict: ...

    def load_state_dict(self, state: dict) -> None: ...

    def dump_buffer(self, path: Path) -> None:
        """Write what must outlive the batch (a replay buffer) into directory ``path``."""
        ...

    def load_buffer(self, path: Path) -> None: ...


def make_algorithm(cfg: TrainConfig, env, actor) -> Algorithm:
    """``algo`` group -> the update rule: SAC (off-policy) or PPO (on-policy)."""
    return ALGORITHMS[cfg.algo.name](cfg, env, actor)
