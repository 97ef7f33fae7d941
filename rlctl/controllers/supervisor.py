"""SUPERVISED RL (paper III.C): an allocation map picks RL or a baseline by relative position.

A zone is a box in polar coordinates of the drone's position relative to its set position
(swarm frame): ``bearing`` in degrees (0 = the drone is ahead of its set position, 90 = on
its left, +-180 = behind) and ``distance`` in metres (``null`` upper bound = infinity).
The zones must cover the plane exactly once. ``rl`` means the discretized policy (DISCRETE
RL); a step whose observation falls off its grid goes to PROPORTIONAL whatever the zone.
Both safeguards stay on after the choice.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn

from rlctl.controllers.baselines import CONTROLLER_KEYS
from rlctl.controllers.safeguards import SafeguardSpec

ZONE_CONTROLLERS = ("rl", "proportional", "pursuit")


@dataclass
class ZoneSpec:
    name: str = "zone"
    controller: str = "proportional"
    bearing: list[float] = field(default_factory=lambda: [-180.0, 180.0])
    distance: list[float | None] = field(default_factory=lambda: [0.0, None])


@dataclass
class SupervisorSpec:
    """YAML group ``supervisor``: the allocation map."""

    name: str = "default"
    zones: list[ZoneSpec] = field(default_factory=list)


class ZoneMapError(ValueError):
    """An allocation map that overlaps, leaves gaps or names an unknown controller."""


def _bounds(zone: ZoneSpec) -> tuple[float, float, float, float]:
    hi = math.inf if zone.distance[1] is None else float(zone.distance[1])
    return float(zone.bearing[0]), float(zone.bearing[1]), float(zone.distance[0]), hi


def validate_zone_map(spec: SupervisorSpec) -> None:
    """Every point of [-180, 180) x [0, inf) in exactly one zone; known controllers only."""
    if not spec.zones:
        raise ZoneMapError("supervisor.zones=[] is invalid: allowed a non-empty list of zones")
    for i, z in enumerate(spec.zones):
        key = f"supervisor.zones[{i}]"
        if z.controller not in ZONE_CONTROLLERS:
            raise ZoneMapError(
                f"{key}.controller={z.controller!r} is invalid: allowed one of {ZONE_CONTROLLERS}"
            )
        b0, b1, d0, d1 = _bounds(z)
        if not (-180 <= b0 < b1 <= 180):
            raise ZoneMapError(
                f"{key}.bearing={list(z.bearing)!r} is invalid: allowed "
                "[low, high] with -180 <= low < high <= 180 degrees"
            )
        if not (0 <= d0 < d1):
            raise ZoneMapError(
                f"{key}.distance={list(z.distance)!r} is invalid: allowed "
                "[low, high] with 0 <= low < high (high null = infinity)"
            )
    boxes = [_bounds(z) for z in spec.zones]
    bearings = sorted({-180.0, 180.0, *(b for x in boxes for b in x[:2])})
    finite = sorted({0.0, *(d for x in boxes for d in x[2:] if math.isfinite(d))})
    distances = [*finite, math.inf]
    for b_lo, b_hi in zip(bearings, bearings[1:], strict=False):
        for d_lo, d_hi in zip(distances, distances[1:], strict=False):
            b = 0.5 * (b_lo + b_hi)
            d = d_lo + 1.0 if math.isinf(d_hi) else 0.5 * (d_lo + d_hi)
            inside = [
                z.name
                for z, x in zip(spec.zones, boxes, strict=True)
                if x[0] <= b < x[1] and x[2] <= d < x[3]
            ]
            where = f"bearing {b_lo:g}..{b_hi:g} deg, distance {d_lo:g}..{d_hi:g} m"
            if not inside:
                raise ZoneMapError(f"supervisor.zones: no zone covers {where}")
            if len(inside) > 1:
                raise ZoneMapError(f"supervisor.zones: {inside} overlap at {where}")


def zone_polygon(zone: ZoneSpec, r_max: float, points: int = 48) -> list[tuple[float, float]]:
    """Outline of a zone in the relative plane (m): outer arc out, inner arc back."""
    b0, b1, d0, d1 = _bounds(zone)
    outer = min(d1, r_max)
    angles = [math.radians(b0 + (b1 - b0) * i / points) for i in range(points + 1)]
    ring = [(outer * math.cos(a), outer * math.sin(a)) for a in angles]
    ring += [(d0 * math.cos(a), d0 * math.sin(a)) for a in reversed(angles)]
    return [*ring, ring[0]]


def drawing_radius(spec: SupervisorSpec) -> float:
    finite = [d for z in spec.zones for d in _bounds(z)[2:] if math.isfinite(d) and d > 0]
    return 1.25 * max(finite, default=10000.0)


def zone_index(spec: SupervisorSpec, rel_pos: torch.Tensor) -> torch.Tensor:
    """Index of the zone holding each relative position (the last bearing edge is 180)."""
    bearing = torch.rad2deg(torch.atan2(rel_pos[..., 1], rel_pos[..., 0]))
    bearing = torch.where(bearing >= 180.0, bearing - 360.0, bearing)
    distance = rel_pos.norm(dim=-1)
    index = torch.full(bearing.shape, -1, dtype=torch.int64)
    for i, zone in enumerate(spec.zones):
        b0, b1, d0, d1 = _bounds(zone)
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

    def forward(self, rel_pos, rel_heading, speed, set_velocity):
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
            uses = torch.tensor([c == name for c in self.zone_controller])[zone.clamp_min(0)]
            action = torch.where(uses[..., None], out, action)
        action = torch.where(clamped[..., None], prop, action)
        return action, zone, clamped


class GridActions(nn.Module):
    """The grid lookup with the controllers' signature; returns (action, off_grid)."""

    def __init__(self, lookup: nn.Module):
        super().__init__()
        self.lookup = lookup

    def forward(self, rel_pos, rel_heading, speed, set_velocity):
        return self.lookup(rel_pos, rel_heading)


def supervised_controller(spec: SupervisorSpec, grid, limits, control, safeguards: SafeguardSpec):
    """``supervised``: allocation map over DISCRETE RL and the baselines, safeguards on."""
    from rlctl.analysis.discrete import GridLookup
    from rlctl.controllers.baselines import Proportional, Pursuit
    from rlctl.controllers.registry import safeguard_module

    validate_zone_map(spec)
    used = {z.controller for z in spec.zones} | {"proportional"}
    modules = {"proportional": Proportional(limits, control)}
    if "pursuit" in used:
        modules["pursuit"] = Pursuit(limits, control)
    if "rl" in used:
        modules["rl"] = GridActions(GridLookup(grid.actions, grid.spec))
    on = SafeguardSpec(**{**safeguards.__dict__, "direction": True, "speed": True})
    return TensorDictSequential(
        TensorDictModule(
            Allocate(spec, modules),
            in_keys=CONTROLLER_KEYS,
            out_keys=["action", "zone", "grid_clamped"],
        ),
        safeguard_module(limits, control, on),
    )
