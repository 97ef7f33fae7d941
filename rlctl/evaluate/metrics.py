"""Per-episode metrics, accumulated online over a batch of episodes with done masks."""

from __future__ import annotations

import math

import torch

METRIC_COLUMNS = [
    "approach_speed",
    "success",
    "time_to_join",
    "direction_violations",
    "compliant",
    "final_distance",
    "zigzags",
    "steps",
    "out_of_grid",
]


class EpisodeTracker:
    """Follow N episodes step by step; each one's numbers freeze when it ends.

    Zigzags are sign changes of the heading relative to the swarm, counted with hysteresis:
    the heading must cross from beyond +threshold to beyond -threshold (or back).
    """

    def __init__(self, reset_td, dt: float, zigzag_threshold_deg: float):
        self.dt = dt
        self.threshold = math.radians(zigzag_threshold_deg)
        self.d0 = reset_td["distance"].clone()
        n = self.d0.shape[0]
        self.active = torch.ones(n, dtype=torch.bool)
        self.steps = torch.zeros(n, dtype=torch.int64)
        self.violations = torch.zeros(n, dtype=torch.int64)
        self.zigzags = torch.zeros(n, dtype=torch.int64)
        self.out_of_grid = torch.zeros(n, dtype=torch.int64)
        self.success = torch.zeros(n, dtype=torch.bool)
        self.final_distance = self.d0.clone()
        self.side = self._side(reset_td["rel_heading"], torch.zeros(n))

    def _side(self, rel_heading, previous):
        side = torch.where(rel_heading > self.threshold, 1.0, previous)
        return torch.where(rel_heading < -self.threshold, -1.0, side)

    def update(self, next_td, out_of_grid: torch.Tensor | None = None) -> torch.Tensor:
        """Take one step; returns where a zigzag ends at this step (the recordings mark it).

        ``out_of_grid``: the grid controller's clamp flags for the step (counted).
        """
        a = self.active
        if out_of_grid is not None:
            self.out_of_grid += a & out_of_grid.reshape(a.shape)
        self.steps += a
        self.violations += a & next_td["violation"].squeeze(-1)
        side = self._side(next_td["rel_heading"], self.side)
        zigzag = a & (side != self.side) & (self.side != 0)
        self.zigzags += zigzag
        self.side = torch.where(a, side, self.side)
        self.final_distance = torch.where(a, next_td["distance"], self.final_distance)
        self.success |= a & next_td["terminated"].squeeze(-1)
        self.active = a & ~next_td["done"].squeeze(-1)
        return zigzag

    @property
    def all_done(self) -> bool:
        return not bool(self.active.any())

    def results(self) -> dict[str, torch.Tensor]:
        """Per-episode metrics ``[N]`` by ``METRIC_COLUMNS``; final once ``all_done``.

        ``approach_speed`` is (initial - final distance) / duration (m/s); ``time_to_join`` (s) is
        NaN for an episode that did not join.
        """
        duration = self.steps.double() * self.dt
        return {
            "approach_speed": (self.d0.double() - self.final_distance.double())
            / duration.clamp_min(self.dt),
            "success": self.success,
            "time_to_join": torch.where(self.success, duration, torch.nan),
            "direction_violations": self.violations,
            "compliant": self.violations == 0,
            "final_distance": self.final_distance.double(),
            "zigzags": self.zigzags,
            "steps": self.steps,
            "out_of_grid": self.out_of_grid,
        }
