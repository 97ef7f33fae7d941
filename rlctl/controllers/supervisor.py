"""SUPERVISED RL (paper III.C): an allocation map picks RL or a baseline by relative position.

The map is ``rlctl.schema.supervisor.SupervisorSpec``. ``rl`` means the discretized policy
(DISCRETE RL); a step whose observation falls off its grid goes to PROPORTIONAL whatever the
zone. Both safeguards stay on after the choice.
"""

from __future__ import annotations

import math
from dataclasses import replace

import torch
from tensordict.nn import TensorDictSequential
from torch import nn

from rlctl.controllers.baselines import CONTROLLER_KEYS
from rlctl.controllers.keyed import KeyedModule
from rlctl.controllers.safeguards import safeguard_module
from rlctl.schema.control import SafeguardSpec
from rlctl.schema.supervisor import (
    SupervisorSpec,
    ZoneSpec,
    validate_zone_map,
    zone_bounds,
)


def zone_polygon(zone: ZoneSpec, r_max: float, points: int = 48) -> list[tuple[float, float]]:
    """Outline of a zone in the relative plane (m): outer arc out, inner arc back."""
    b0, b1, d0, d1 = zone_bounds(zone)
    outer = min(d1, r_max)
    angles = [math.radians(b0 + (b1 - b0) * i / points) for i in range(points + 1)]
    ring = [(outer * math.cos(a), outer * math.sin(a)) for a in angles]
    ring += [(d0 * math.cos(a), d0 * math.sin(a)) for a in reversed(angles)]
    return [*ring, ring[0]]


def drawing_radius(spec: SupervisorSpec) -> float:
    """Radius (m) unbounded zones are drawn to: 1.25 x the largest finite zone edge."""
    finite = [d for z in spec.zones for d in zone_bounds(z)[2:] if math.isfinite(d) and d > 0]
    return 1.25 * max(finite, default=10000.0)


def zone_index(spec: SupervisorSpec, rel_pos: torch.Tensor) -> torch.Tensor:
    """Index of the zone holding each relative position (the last bearing edge is 180)."""
    bearing = torch.rad2deg(torch.atan2(rel_pos[..., 1], rel_pos[..., 0]))
    bearing = torch.where(bearing >= 180.0, bearing - 360.0, bearing)
    distance = rel_pos.norm(dim=-1)
    index = torch.full(bearing.shape, -1, dtype=torch.int64, device=bearing.device)
    for i, zone in enumerate(spec.zones):
        b0, b1, d0, d1 = zone_bounds(zone)
        inside = (bearing >= b0) & (bearing < b1) & (distance >= d0) & (distance < d1)
        index = torch.where(inside & (index < 0), i, index)
    return index


class Allocate(nn.Module):
    """Pick each env's action from the controller its zone names (off-grid -> PROPORTIONAL)."""

    def __init__(self, spec: SupervisorSpec, controllers: dict[str, nn.Module]):
        super().__init__()
        self.spec = spec
        self.controllers = nn.ModuleDict(controllers)
        self.zone_controller = [z.controller for z in spec.zones]
        for name in controllers:  # which zones each controller flies; moves with .to()
            uses = torch.tensor([c == name for c in self.zone_controller])
            self.register_buffer(f"_zones_of_{name}", uses, persistent=False)

    def forward(self, rel_pos, rel_heading, speed, set_velocity):
        """(action, zone index, off-grid mask) per env, from the ``CONTROLLER_KEYS`` inputs."""
        zone = zone_index(self.spec, rel_pos)
        inputs = (rel_pos, rel_heading, speed, set_velocity)
        prop = self.controllers["proportional"](*inputs)
        action = prop
        clamped = torch.zeros_like(zone, dtype=torch.bool)
        for name, module in self.controllers.items():
            if name == "proportional":
                continue
            out = module(*inputs)
            if name == "rl":
                out, clamped = out
            uses = getattr(self, f"_zones_of_{name}")[zone.clamp_min(0)]
            action = torch.where(uses[..., None], out, action)
        action = torch.where(clamped[..., None], prop, action)
        return action, zone, clamped


class GridActions(nn.Module):
    """The grid lookup with the controllers' signature; returns (action, handed_off).

    With a ``trust`` map (``supervisor.trust_map``), a step in a cell the certificate did not
    prove is handed to PROPORTIONAL like a step off the grid.
    """

    def __init__(self, lookup: nn.Module, trust: nn.Module | None = None):
        super().__init__()
        self.lookup, self.trust = lookup, trust

    def forward(self, rel_pos, rel_heading, speed, set_velocity):
        action, off_grid = self.lookup(rel_pos, rel_heading)
        if self.trust is not None:
            off_grid = off_grid | ~self.trust(rel_pos, rel_heading)
        return action, off_grid


def zone_controllers(spec: SupervisorSpec) -> list[str]:
    """The controllers the map names, PROPORTIONAL always (it flies off-grid steps)."""
    used = {z.controller for z in spec.zones} | {"proportional"}
    return [name for name in ("proportional", "pursuit", "rl") if name in used]


def supervised_controller(
    spec: SupervisorSpec,
    modules: dict[str, nn.Module],
    limits,
    control,
    safeguards: SafeguardSpec,
):
    """``supervised``: allocation map over ``modules`` (by zone controller name), then the
    direction and speed safeguards. ``modules["rl"]`` returns (action, off_grid)."""
    validate_zone_map(spec)  # a gap would send positions to zone 0's controller
    on = replace(safeguards, direction=True, speed=True)
    return TensorDictSequential(
        KeyedModule(
            Allocate(spec, modules),
            in_keys=CONTROLLER_KEYS,
            out_keys=["action", "zone", "grid_clamped"],
        ),
        safeguard_module(limits, control, on),
    )


def zone_outlines(spec: SupervisorSpec) -> list[tuple[str, str, list[tuple[float, float]]]]:
    """(name, controller, outline in m) of every zone: what the recordings and plots draw."""
    r_max = drawing_radius(spec)
    return [(z.name, z.controller, zone_polygon(z, r_max)) for z in spec.zones]
