"""Swarm-centre trajectories: piecewise-constant turn rate, batched over episodes.

A trajectory is a list of segments with an end time and a turn rate each. Straights carry
a slight curve (a very large radius), turns a random radius, angle and direction. The last
segment never ends. Everything is a tensor ``[K, N]`` (segment-major, so each segment's
row is contiguous over episodes and the compiled step vectorizes over N) and thousands of
swarms advance in one tensor op.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch


@dataclass
class SwarmSpec:
    """Random distribution of one scenario's swarm trajectories."""

    turns: list[int] = field(default_factory=lambda: [0, 1])
    """Number of turns per episode, inclusive range."""
    first_straight: list[float] = field(default_factory=lambda: [0.0, 300.0])
    """Duration of the straight flown before the first turn (s)."""
    straight: list[float] = field(default_factory=lambda: [60.0, 240.0])
    """Duration of the straights between turns (s)."""
    turn_radius: list[float] = field(default_factory=lambda: [3000.0, 10000.0])
    """Turn radius range (m); must exceed swarm_speed^2 / a_lat_max so members can follow."""
    turn_angle: list[float] = field(default_factory=lambda: [30.0, 180.0])
    """Heading change of one turn (degrees)."""
    curve_radius_min: float = 100000.0
    """Smallest radius of the slight curve on straights (m)."""


@dataclass
class SwarmPlan:
    """Sampled trajectories: segment end times ``[K, N]`` and turn rates ``[K, N]``."""

    seg_end: torch.Tensor
    seg_rate: torch.Tensor

    def turn_rate(self, time: torch.Tensor) -> torch.Tensor:
        """Turn rate (rad/s) in force at ``time`` ``[N]``."""
        return turn_rate(self.seg_end, self.seg_rate, time)


def turn_rate(seg_end: torch.Tensor, seg_rate: torch.Tensor, time: torch.Tensor) -> torch.Tensor:
    """Rate of the segment [previous end, end) that holds ``time``: a masked sum, no gather.

    The segments partition [0, inf), so exactly one term is non-zero and the sum is exact;
    unlike a gather it vectorizes when the env step is compiled.
    """
    start = torch.cat((torch.zeros_like(seg_end[:1]), seg_end[:-1]))
    return torch.where((time >= start) & (time < seg_end), seg_rate, 0.0).sum(0)


def _uniform(lo: float, hi: float, shape, gen: torch.Generator) -> torch.Tensor:
    return lo + (hi - lo) * torch.rand(shape, generator=gen)


def sample_plan(spec: SwarmSpec, n: int, swarm_speed: float, gen: torch.Generator) -> SwarmPlan:
    """Sample ``n`` trajectories: straight, turn, straight, turn, ..., final straight."""
    max_turns = spec.turns[1]
    k = 2 * max_turns + 1
    n_turns = torch.randint(spec.turns[0], max_turns + 1, (n,), generator=gen)
    curve = swarm_speed / spec.curve_radius_min
    rate = _uniform(-curve, curve, (n, k), gen)
    duration = _uniform(*spec.straight, (n, k), gen)
    duration[:, 0] = _uniform(*spec.first_straight, (n,), gen)
    if max_turns > 0:
        radius = _uniform(*spec.turn_radius, (n, max_turns), gen)
        angle = torch.deg2rad(_uniform(*spec.turn_angle, (n, max_turns), gen))
        sign = torch.randint(0, 2, (n, max_turns), generator=gen) * 2 - 1
        turn_rate = sign * swarm_speed / radius
        is_turn = torch.arange(max_turns).unsqueeze(0) < n_turns.unsqueeze(1)
        rate[:, 1::2] = torch.where(is_turn, turn_rate, rate[:, 1::2])
        duration[:, 1::2] = torch.where(is_turn, angle / turn_rate.abs(), duration[:, 1::2])
    seg_end = duration.cumsum(-1)
    seg_end[:, -1] = math.inf
    return SwarmPlan(seg_end=seg_end.T.contiguous(), seg_rate=rate.T.contiguous())


def concat_plans(old: SwarmPlan, new: SwarmPlan, mask: torch.Tensor) -> SwarmPlan:
    """Replace the trajectories of the episodes in ``mask`` (partial reset)."""
    return SwarmPlan(
        seg_end=torch.where(mask, new.seg_end, old.seg_end),
        seg_rate=torch.where(mask, new.seg_rate, old.seg_rate),
    )
