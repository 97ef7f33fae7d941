"""YAML group ``supervisor``: the allocation map of SUPERVISED RL (paper III.C).

A zone is a box in polar coordinates of the drone's position relative to its set position
(swarm frame): ``bearing`` in degrees (0 = the drone is ahead of its set position, 90 = on
its left, +-180 = behind) and ``distance`` in metres (``null`` upper bound = infinity).
The zones must cover the plane exactly once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from rlctl.schema.checks import ConfigError, require

ZONE_CONTROLLERS = ("rl", "proportional", "pursuit")
"""What a zone may name: ``rl`` is the discretized policy (DISCRETE RL)."""


@dataclass
class ZoneSpec:
    """One zone: ``controller`` flies where bearing (deg) and distance (m) fall in its box.

    Both ranges are [low, high); ``distance`` high ``null`` is infinity.
    """

    name: str = "zone"
    """The zone's name, as events and the allocation map show it."""
    controller: str = "proportional"
    """Who flies in the zone: rl (DISCRETE RL, the grid), proportional or pursuit."""
    bearing: list[float] = field(default_factory=lambda: [-180.0, 180.0])
    """[low, high) of the drone's bearing from its set position (deg, 0 = ahead, 90 = on
    its left, +-180 = behind)."""
    distance: list[float | None] = field(default_factory=lambda: [0.0, None])
    """[low, high) of the drone's distance to its set position (m; high null = infinity)."""


def default_zones() -> list[ZoneSpec]:
    """DISCRETE RL inside the policy's domain (28 km), PROPORTIONAL out of bound."""
    return [
        ZoneSpec("domain", "rl", [-180.0, 180.0], [0.0, 28000.0]),
        ZoneSpec("out_of_bound", "proportional", [-180.0, 180.0], [28000.0, None]),
    ]


@dataclass
class SupervisorSpec:
    """The allocation map: a name and its zones (``supervisor=paper`` for the paper's)."""

    name: str = "default"
    """The map's name, as recorded in outputs."""
    zones: list[ZoneSpec] = field(default_factory=default_zones)
    """Zones: a bearing and a distance range from the set position, and the controller
    that flies there; every point must lie in exactly one zone."""
    trust_map: str | None = None
    """A ``trust_map.pt`` from ``rlctl certify`` of the grid's policy: ``rl`` zones fly the
    grid only in cells where the certificate proved every property; elsewhere PROPORTIONAL."""


def zone_bounds(zone: ZoneSpec) -> tuple[float, float, float, float]:
    """(bearing low, bearing high, distance low, distance high) with inf for ``null``."""
    hi = math.inf if zone.distance[1] is None else float(zone.distance[1])
    return float(zone.bearing[0]), float(zone.bearing[1]), float(zone.distance[0]), hi


def _validate_zone(key: str, zone: ZoneSpec) -> None:
    require(
        zone.controller in ZONE_CONTROLLERS,
        f"{key}.controller",
        zone.controller,
        f"one of {ZONE_CONTROLLERS}",
    )
    b0, b1, d0, d1 = zone_bounds(zone)
    require(
        -180 <= b0 < b1 <= 180,
        f"{key}.bearing",
        list(zone.bearing),
        "[low, high] with -180 <= low < high <= 180 degrees",
    )
    require(
        0 <= d0 < d1,
        f"{key}.distance",
        list(zone.distance),
        "[low, high] with 0 <= low < high (high null = infinity)",
    )


def validate_zone_map(spec: SupervisorSpec) -> None:
    """Every point of [-180, 180) x [0, inf) in exactly one zone; known controllers only."""
    require(len(spec.zones) > 0, "supervisor.zones", [], "a non-empty list of zones")
    for i, zone in enumerate(spec.zones):
        _validate_zone(f"supervisor.zones[{i}]", zone)
    boxes = [zone_bounds(z) for z in spec.zones]
    bearings = sorted({-180.0, 180.0, *(b for x in boxes for b in x[:2])})
    finite = sorted({0.0, *(d for x in boxes for d in x[2:] if math.isfinite(d))})
    distances = [*finite, math.inf]
    # one probe point per elementary cell of the zone edges decides coverage exactly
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
                raise ConfigError(f"supervisor.zones: no zone covers {where}")
            if len(inside) > 1:
                raise ConfigError(f"supervisor.zones: {inside} overlap at {where}")
