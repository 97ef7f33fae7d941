"""What flying a batch of episodes gives: per-episode metrics and step-by-step traces."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch


@dataclass
class EpisodeBatch:
    """Metrics of N episodes, and step-by-step traces ``[T + 1, R, ...]`` of the first R."""

    metrics: dict[str, torch.Tensor]
    traces: dict[str, torch.Tensor]
    lengths: torch.Tensor
    episodes: torch.Tensor | None = None
    """Episode indices of the R traced ones (None: 0..R-1)."""
    flown_by: list[str] | None = None
    """Per episode, the controller that flew it (the reference's members; None: the
    controller evaluated)."""

    def traced_episodes(self) -> list[int]:
        n = len(self.lengths)
        return list(range(n)) if self.episodes is None else self.episodes.tolist()

    def to_arrays(self) -> dict:
        """The batch as numpy arrays and lists: what a worker process sends back (a torch
        tensor would travel as a shared-memory file descriptor, one per tensor)."""
        return {
            "metrics": {k: v.numpy() for k, v in self.metrics.items()},
            "traces": {k: v.numpy() for k, v in self.traces.items()},
            "lengths": self.lengths.numpy(),
            "episodes": None if self.episodes is None else self.episodes.numpy(),
            "flown_by": self.flown_by,
        }

    @classmethod
    def from_arrays(cls, arrays: dict) -> EpisodeBatch:
        """The inverse of ``to_arrays``: the same values, bit for bit."""

        def tensor(a: np.ndarray) -> torch.Tensor:
            return torch.from_numpy(a)

        episodes = arrays["episodes"]
        return cls(
            metrics={k: tensor(v) for k, v in arrays["metrics"].items()},
            traces={k: tensor(v) for k, v in arrays["traces"].items()},
            lengths=tensor(arrays["lengths"]),
            episodes=None if episodes is None else tensor(episodes),
            flown_by=arrays["flown_by"],
        )
