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

from rlctl.sim.random import integers, signs, uniform_range


@dataclass
class SwarmSpec:
    """Random distribution of one scenario's swarm trajectories."""

    turns: list[int] = field(default_factory=lambda: [0, 1])
    """Number of turns per episode, inclusive range."""
    first_straight: list[float] = field(default_factory=lambda: [0.0, 300.0])
    """Duration of the straight flown before the first turn (s)."""
    straight: list[float] = field(default_factory=lambda: [60.0, 240.0])
    """Duration of the straights between turns (s)."""
    turn_radius: list[float] = field(default_factory=lambda: [5500.0, 15000.0])
    """Turn radius range (m); at least ``rlctl.sim.physics.min_turn_radius`` (5295 m with
    the default physics and 2 km offsets), so that every drone can follow and every set
    point moves within [v_min, v_max]."""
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

    def turns_begun(self, time: torch.Tensor, straight_rate: float) -> torch.Tensor:
        """How many turns (segments faster than ``straight_rate``, the slight curve of the
        straights) have begun before ``time`` ``[N]``."""
        start = torch.cat((torch.zeros_like(self.seg_end[:1]), self.seg_end[:-1]))
        return ((start < time) & (self.seg_rate.abs() > straight_rate)).sum(0)


def turn_rate(seg_end: torch.Tensor, seg_rate: torch.Tensor, time: torch.Tensor) -> torch.Tensor:
    """Rate of the segment [previous end, end) that holds ``time``: a masked sum, no gather.

    The segments partition [0, inf), so exactly one term is non-zero and the sum is exact;
    unlike a gather it vectorizes when the env step is compiled.
    """
    start = torch.cat((torch.zeros_like(seg_end[:1]), seg_end[:-1]))
    return torch.where((time >= start) & (time < seg_end), seg_rate, 0.0).sum(0)


def sample_plan(spec: SwarmSpec, keys: torch.Tensor, swarm_speed: float) -> SwarmPlan:
    """Trajectories of the episodes with ``keys`` ``[N]``: straight, turn, ..., final straight."""
    max_turns = spec.turns[1]
    k = 2 * max_turns + 1
    n_turns = integers(keys, "turns", spec.turns[0], max_turns)
    curve = swarm_speed / spec.curve_radius_min
    rate = uniform_range(keys, "curve_rate", -curve, curve, k)
    duration = uniform_range(keys, "straight", *spec.straight, k)
    duration[:, 0] = uniform_range(keys, "first_straight", *spec.first_straight)
    if max_turns > 0:
        radius = uniform_range(keys, "turn_radius", *spec.turn_radius, max_turns)
        angle = torch.deg2rad(uniform_range(keys, "turn_angle", *spec.turn_angle, max_turns))
        turn_rate = signs(keys, "turn_side", max_turns) * swarm_speed / radius
        is_turn = torch.arange(max_turns, device=keys.device).unsqueeze(0) < n_turns.unsqueeze(1)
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
