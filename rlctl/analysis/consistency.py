"""Local analysis of a controller over the grid, and the automatic consistency checks.

The paper checked its charts by eye; these checks do it for every cell:

1. **symmetry**: mirroring the situation left/right (y -> -y, theta -> -theta) must mirror
   the chosen heading and keep the speed;
2. **discontinuity**: the action must not jump between neighbouring positions of a slice;
3. **goal progress**: the chosen velocity must close on the set position wherever a
   compliant velocity can (the paper's flaw: flying straight at y > 20 km);
4. **direction**: the command (after the safeguards, when enabled) keeps |heading| <= 90 deg.

Commands are judged as commanded: the heading is relative to the swarm, the velocity the
one the drone is told to fly, in a straight swarm. Cells on the mirror plane that are their
own mirror (y = 0, theta in {0, 180}) are excluded from the symmetry check: a deterministic
policy must pick a side there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch

from rlctl.analysis.discrete import controller_actions
from rlctl.controllers.intercept import intercept_velocity
from rlctl.schema.analysis import ChecksSpec
from rlctl.schema.grid import GridSpec
from rlctl.sim.physics import (
    FlightLimits,
    closing_speed,
    closing_speed_bound,
    denormalize_action,
    relative_velocity,
    wrap_angle,
)

CHECKS = ("symmetry", "discontinuity", "goal_progress", "direction")
OVERRIDE_RULES = ("direction", "convergence", "speed")
"""The safeguard rules, as ``rlctl.controllers.safeguards`` flags them."""


@dataclass
class GridAnalysis:
    """The controller's command on every cell and the physics reference beside it."""

    spec: GridSpec
    limits: FlightLimits
    heading: torch.Tensor
    """Commanded heading relative to the swarm (rad), ``[Nx, Ny, Nt]``."""
    speed: torch.Tensor
    """Commanded speed (m/s)."""
    closing: torch.Tensor
    """Closing speed of the commanded velocity toward the set position (m/s)."""
    best_closing: torch.Tensor
    """Best closing speed any compliant velocity reaches at each position (m/s), ``[Nx, Ny]``:
    an instant's, which may not last (abeam: v_max while falling behind)."""
    sustained_closing: torch.Tensor
    """Best closing speed that can be kept all the way in (m/s), ``[Nx, Ny]``: distance /
    the relaxed problem's earliest join (INTERCEPT's straight line, ``intercept_velocity``),
    which no compliant trajectory beats on average from that position (straight swarm)."""
    flags: dict[str, torch.Tensor] = field(default_factory=dict)
    overrides: dict[str, torch.Tensor] = field(default_factory=dict)
    """Cells where a safeguard rule replaced the controller's command, by rule
    (``direction``, ``convergence``: PROPORTIONAL's heading flown; ``speed``: its speed);
    empty for a controller without safeguards."""


def analyze_controller(controller, spec: GridSpec, limits: FlightLimits) -> GridAnalysis:
    """One batched pass of ``controller`` over the grid, then the physics reference."""
    out = controller_actions(controller, spec, limits.swarm_speed)
    heading, speed = denormalize_action(out["action"].float(), limits)
    heading = wrap_angle(heading)
    rel_pos = out["rel_pos"]
    closing = closing_speed(rel_pos, relative_velocity(heading, speed, limits.swarm_speed))
    plane = rel_pos[:, :, 0]
    bearing = torch.atan2(-plane[..., 1], -plane[..., 0])
    best = closing_speed_bound(bearing, limits)
    set_velocity = plane.new_tensor([limits.swarm_speed, 0.0]).expand_as(plane)
    _, join_time = intercept_velocity(plane, set_velocity, limits.v_max)
    sustained = plane.norm(dim=-1) / join_time
    overrides = {
        rule: out[f"safeguard_{rule}"].reshape(heading.shape).bool()
        for rule in OVERRIDE_RULES
        if f"safeguard_{rule}" in out
    }
    return GridAnalysis(spec, limits, heading, speed, closing, best, sustained, overrides=overrides)


def against_swarm(analysis: GridAnalysis) -> torch.Tensor:
    """``[Nx, Ny, Nt]``: the command points against the swarm (|heading| > 90 deg), the
    direction check's rule, which the charts and the recording draw in magenta too."""
    return analysis.heading.abs() > math.pi / 2 + 1e-6


def sustained_share(analysis: GridAnalysis) -> torch.Tensor:
    """Closing speed / ``sustained_closing``, ``[Nx, Ny, Nt]``: 1 is the best pace that
    lasts; above 1 is faster only for a while (a weave's leg, abeam at v_max); NaN at
    the set position itself."""
    sustained = analysis.sustained_closing[..., None]
    return torch.where(sustained > 1e-6, analysis.closing / sustained, math.nan)


def _neighbour_jump(values: torch.Tensor, angular: bool) -> torch.Tensor:
    """Largest absolute difference of each cell to its 4 position neighbours."""
    jump = torch.zeros_like(values)
    for dim in (0, 1):
        diff = values.diff(dim=dim)
        diff = wrap_angle(diff).abs() if angular else diff.abs()
        pad = [0, 0] * (values.dim() - 1 - dim)
        lead = torch.nn.functional.pad(diff, [*pad, 1, 0])
        trail = torch.nn.functional.pad(diff, [*pad, 0, 1])
        jump = torch.maximum(jump, torch.maximum(lead, trail))
    return jump


def run_checks(analysis: GridAnalysis, checks: ChecksSpec) -> dict[str, dict]:
    """Flag masks in ``analysis.flags`` and a JSON-ready report of every check."""
    a, spec, lim = analysis, analysis.spec, analysis.limits
    rel_pos, rel_heading = spec.cells()
    mirror = spec.mirror_theta_index()
    m_heading = a.heading.flip(1)[:, :, mirror]
    m_speed = a.speed.flip(1)[:, :, mirror]
    heading_err = wrap_angle(a.heading + m_heading).abs()
    speed_err = (a.speed - m_speed).abs()
    self_mirror = (rel_pos[..., 1] == 0) & (wrap_angle(2 * rel_heading).abs() < 1e-6)
    sym = (
        (heading_err > math.radians(checks.symmetry_heading_deg))
        | (speed_err > checks.symmetry_speed)
    ) & ~self_mirror

    heading_jump = _neighbour_jump(a.heading, angular=True)
    speed_jump = _neighbour_jump(a.speed, angular=False)
    span = lim.v_max - lim.v_min
    jumps = (heading_jump > math.radians(checks.jump_heading_deg)) | (
        speed_jump > checks.jump_speed_fraction * span
    )

    far = rel_pos.norm(dim=-1) > checks.min_distance
    reachable = a.best_closing[..., None].expand_as(a.closing) > checks.min_closing
    stalled = far & reachable & (a.closing < checks.min_closing)

    wrong_way = against_swarm(a)

    a.flags = {
        "symmetry": sym,
        "discontinuity": jumps,
        "goal_progress": stalled,
        "direction": wrong_way,
    }
    details = {
        "symmetry": {
            "max_heading_error_deg": math.degrees(float(heading_err[~self_mirror].max())),
            "mean_heading_error_deg": math.degrees(float(heading_err[~self_mirror].mean())),
            "max_speed_error": float(speed_err[~self_mirror].max()),
            "excluded_self_mirror_cells": int(self_mirror.sum()),
        },
        "discontinuity": {
            "max_heading_jump_deg": math.degrees(float(heading_jump.max())),
            "max_speed_jump": float(speed_jump.max()),
        },
        "goal_progress": {
            "cells_beyond_min_distance": int(far.sum()),
            "min_closing_ratio": float(
                (a.closing / a.best_closing[..., None].clamp_min(1e-6))[far & reachable].min()
            )
            if bool((far & reachable).any())
            else None,
        },
        "direction": {"max_abs_heading_deg": math.degrees(float(a.heading.abs().max()))},
    }
    # how far past its threshold each cell is (1 = at it): what orders the worst cells
    severity = {
        "symmetry": torch.maximum(
            heading_err / math.radians(checks.symmetry_heading_deg),
            speed_err / max(checks.symmetry_speed, 1e-9),
        ),
        "discontinuity": torch.maximum(
            heading_jump / math.radians(checks.jump_heading_deg),
            speed_jump / max(checks.jump_speed_fraction * span, 1e-9),
        ),
        "goal_progress": checks.min_closing - a.closing,
        "direction": a.heading.abs() - math.pi / 2,
    }
    report = {}
    for name in CHECKS:
        mask = a.flags[name]
        report[name] = {
            "cells": mask.numel(),
            "flagged": int(mask.sum()),
            "fraction": float(mask.float().mean()),
            **details[name],
            "worst_examples": _worst(mask, severity[name], a, rel_pos, rel_heading),
        }
    return report


def _worst(mask, severity, analysis, rel_pos, rel_heading, limit: int = 5) -> list[dict]:
    """The ``limit`` flagged cells furthest past the check's threshold, worst first: where
    they are (m, deg) and what the controller commands there."""
    idx = mask.nonzero()
    order = severity[mask].argsort(descending=True, stable=True)[:limit]
    return [
        {
            "x": float(rel_pos[tuple(i)][0]),
            "y": float(rel_pos[tuple(i)][1]),
            "theta_deg": round(math.degrees(float(rel_heading[tuple(i)])), 3),
            "heading_deg": round(math.degrees(float(analysis.heading[tuple(i)])), 2),
            "speed": round(float(analysis.speed[tuple(i)]), 2),
            "closing": round(float(analysis.closing[tuple(i)]), 2),
        }
        for i in idx[order]
    ]


def domain_split(mask: torch.Tensor, spec: GridSpec, domain) -> dict[str, int]:
    """Flagged cells inside / outside the training domain (``domain``'s spawn box)."""
    rel_pos, _ = spec.cells()
    inside = domain.spawn_region(rel_pos)
    return {"inside": int((mask & inside).sum()), "outside": int((mask & ~inside).sum())}
