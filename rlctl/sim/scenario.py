"""Scenarios: the initial-condition distributions, end condition and time limit of a test.

The drone spawns at an offset from its set position expressed in the swarm frame: ``along``
the swarm's velocity (positive = ahead of the set position) and ``lateral`` to it, whose sign
is drawn at random, so every scenario is left/right symmetric.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch

from rlctl.sim.physics import FlightLimits, rotate
from rlctl.sim.swarm import SwarmSpec, _uniform


@dataclass
class ScenarioSpec:
    """One scenario; every field is a YAML key under ``scenario``."""

    name: str = "train"
    along: list[float] = field(default_factory=lambda: [-30000.0, 30000.0])
    """Spawn offset from the set position along the swarm velocity (m, > 0 = ahead)."""
    lateral: list[float] = field(default_factory=lambda: [0.0, 20000.0])
    """|Spawn offset| across the swarm velocity (m); the side is drawn at random."""
    rel_heading: list[float] = field(default_factory=lambda: [-90.0, 90.0])
    """Initial drone heading relative to the swarm (degrees)."""
    speed: list[float] | None = None
    """Initial drone speed (m/s); null = uniform in [v_min, v_max]."""
    offset_max: float = 2000.0
    """Formation offsets are uniform in [-offset_max, offset_max]^2 (m)."""
    end_distance: float = 1500.0
    """Joined when closer than this (m) ..."""
    speed_tolerance: float | None = 0.05
    """... and |v_drone - v_swarm| (vector difference) < speed_tolerance * swarm_speed;
    null = the distance alone ends the episode (the benchmark tables time the approach)."""
    max_steps: int | None = None
    """Time limit in control steps; null = env.max_steps."""
    max_distance: float = 100000.0
    """Truncate the episode when the drone is farther than this from its set position (m)."""
    swarm: SwarmSpec = field(default_factory=SwarmSpec)


@dataclass
class InitialState:
    """World-frame initial conditions ``[N]`` / ``[N, 2]``; the swarm starts at the origin."""

    drone_pos: torch.Tensor
    drone_heading: torch.Tensor
    drone_speed: torch.Tensor
    offset: torch.Tensor
    swarm_heading: torch.Tensor


def sample_initial_state(
    spec: ScenarioSpec, limits: FlightLimits, n: int, gen: torch.Generator
) -> InitialState:
    """Draw ``n`` initial states of ``spec`` from ``gen`` (world frame: m, rad, m/s).

    The swarm heading is uniform; the spawn offset is drawn in the swarm frame, side at random.
    """
    swarm_heading = _uniform(-math.pi, math.pi, (n,), gen)
    offset = _uniform(-spec.offset_max, spec.offset_max, (n, 2), gen)
    along = _uniform(*spec.along, (n,), gen)
    side = torch.randint(0, 2, (n,), generator=gen) * 2 - 1
    lateral = side * _uniform(*spec.lateral, (n,), gen)
    rel_heading = torch.deg2rad(_uniform(*spec.rel_heading, (n,), gen))
    lo, hi = spec.speed if spec.speed is not None else (limits.v_min, limits.v_max)
    speed = _uniform(lo, hi, (n,), gen)
    set_pos = rotate(offset, swarm_heading)
    drone_pos = set_pos + rotate(torch.stack((along, lateral), dim=-1), swarm_heading)
    return InitialState(
        drone_pos=drone_pos,
        drone_heading=swarm_heading + rel_heading,
        drone_speed=speed,
        offset=offset,
        swarm_heading=swarm_heading,
    )
