"""What flying a batch of episodes gives: per-episode metrics and step-by-step traces."""

from __future__ import annotations

from dataclasses import dataclass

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
