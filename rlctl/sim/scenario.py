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
from rlctl.sim.random import signs, uniform_range
from rlctl.sim.swarm import SwarmSpec


@dataclass
class ScenarioSpec:
    """One scenario; every field is a YAML key under ``scenario``."""

    name: str = "train"
    """A label of the scenario (the tables name a scenario by its library key)."""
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
    """Joined when closer than this to the set position (m), and as fast (``speed_tolerance``)."""
    speed_tolerance: float | None = 0.05
    """Joined also needs |v_drone - v_swarm| (vector difference) < speed_tolerance * swarm_speed;
    null = the distance alone ends the episode (the benchmark tables time the approach)."""
    max_steps: int | None = None
    """Time limit in control steps; null = env.max_steps."""
    max_distance: float = 100000.0
    """Truncate the episode when the drone is farther than this from its set position (m)."""
    swarm: SwarmSpec = field(default_factory=SwarmSpec)

    def spawn_region(self, rel_pos: torch.Tensor) -> torch.Tensor:
        """Whether relative positions ``[..., 2]`` lie in the spawn box (either side)."""
        lateral = max(abs(self.lateral[0]), abs(self.lateral[1]))
        x = rel_pos[..., 0]
        return (x >= self.along[0]) & (x <= self.along[1]) & (rel_pos[..., 1].abs() <= lateral)


@dataclass
class InitialState:
    """World-frame initial conditions ``[N]`` / ``[N, 2]``; the swarm starts at the origin."""

    drone_pos: torch.Tensor
    drone_heading: torch.Tensor
    drone_speed: torch.Tensor
    offset: torch.Tensor
    swarm_heading: torch.Tensor


def sample_initial_state(
    spec: ScenarioSpec, limits: FlightLimits, keys: torch.Tensor
) -> InitialState:
    """Initial states of the episodes with ``keys`` ``[N]`` (world frame: m, rad, m/s).

    The swarm heading is uniform; the spawn offset is drawn in the swarm frame, side at
    random, and redrawn while it lies within ``end_distance`` of the set position (an
    episode that starts joined measures nothing; ``validate_scenario`` makes sure a spawn
    box is mostly outside that disc, so the redraws end fast).
    """
    swarm_heading = uniform_range(keys, "swarm_heading", -math.pi, math.pi)
    offset = uniform_range(keys, "offset", -spec.offset_max, spec.offset_max, 2)
    along, lateral = _spawn_offset(spec, keys)
    lateral = signs(keys, "side") * lateral
    rel_heading = torch.deg2rad(uniform_range(keys, "rel_heading", *spec.rel_heading))
    lo, hi = spec.speed if spec.speed is not None else (limits.v_min, limits.v_max)
    speed = uniform_range(keys, "speed", lo, hi)
    set_pos = rotate(offset, swarm_heading)
    drone_pos = set_pos + rotate(torch.stack((along, lateral), dim=-1), swarm_heading)
    return InitialState(
        drone_pos=drone_pos,
        drone_heading=swarm_heading + rel_heading,
        drone_speed=speed,
        offset=offset,
        swarm_heading=swarm_heading,
    )


MAX_SPAWN_DRAWS = 1000


def _spawn_offset(spec: ScenarioSpec, keys: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(along, |lateral|) uniform in the spawn box outside the end disc (rejection)."""
    along = torch.empty(keys.shape, device=keys.device)
    lateral = torch.empty(keys.shape, device=keys.device)
    todo = torch.ones(keys.shape, dtype=torch.bool, device=keys.device)
    for attempt in range(MAX_SPAWN_DRAWS):
        k = keys[todo]
        a = uniform_range(k, f"along/{attempt}", *spec.along)
        b = uniform_range(k, f"lateral/{attempt}", *spec.lateral)
        along[todo], lateral[todo] = a, b
        todo[todo.clone()] = torch.hypot(a, b) <= spec.end_distance
        if not todo.any():
            return along, lateral
    raise RuntimeError(f"scenario {spec.name}: no spawn outside end_distance")
