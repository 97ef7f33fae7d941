"""Exhaustive verification of a discretized policy with its safeguards.

Every cell's stored action is put through the safeguards at the cell's centre and at its
26 boundary points (offsets of +-0.499 step on each axis: every state the lookup maps to
that cell, up to a step's rounding), and the resulting command is checked against the
direction constraint (|heading| <= 90 deg relative to the swarm) and the speed limits.
The safeguards are stateless, so these checks cover each cell's whole box, for a straight
swarm (set velocity = swarm velocity).
"""

from __future__ import annotations

import itertools
import math

import torch

from rlctl.controllers.safeguards import apply_safeguards
from rlctl.policies.learned import DiscretePolicy
from rlctl.schema.control import ControlSpec, SafeguardSpec
from rlctl.sim.physics import FlightLimits, denormalize_action, wrap_angle

OFFSETS = list(itertools.product((-0.499, 0.0, 0.499), repeat=3))


@torch.no_grad()
def verify_grid(
    grid: DiscretePolicy,
    limits: FlightLimits,
    control: ControlSpec,
    safeguards: SafeguardSpec,
) -> dict:
    """Check every cell's box with the safeguards on; a JSON-ready report."""
    spec = grid.spec
    rel_pos, rel_heading = spec.cells()
    cmd_heading, cmd_speed = denormalize_action(grid.actions, limits)
    steps = torch.tensor([spec.dx, spec.dy])
    dtheta = math.radians(spec.dtheta)
    set_velocity = torch.zeros_like(rel_pos)
    set_velocity[..., 0] = limits.swarm_speed
    failing = torch.zeros(rel_heading.shape, dtype=torch.bool)
    raw_wrong_way = wrap_angle(cmd_heading).abs() > math.pi / 2 + 1e-6
    worst = 0.0
    for ox, oy, ot in OFFSETS:
        pos = rel_pos + steps * torch.tensor([ox, oy])
        theta = rel_heading + ot * dtheta
        heading, speed, _ = apply_safeguards(
            pos, theta, set_velocity, cmd_heading, cmd_speed, limits, control, safeguards
        )
        heading = wrap_angle(heading)
        bad = (heading.abs() > math.pi / 2 + 1e-6) | ~torch.isfinite(heading)
        bad |= (speed < limits.v_min - 1e-3) | (speed > limits.v_max + 1e-3) | ~speed.isfinite()
        failing |= bad
        worst = max(worst, math.degrees(float(heading.abs().max())))
    return {
        "cells_checked": failing.numel(),
        "points_per_cell": len(OFFSETS),
        "cells_failing": int(failing.sum()),
        "max_abs_heading_deg": worst,
        "cells_wrong_way_without_safeguards": int(raw_wrong_way.sum()),
        "variant": grid.variant["name"],
    }


def verification_markdown(report: dict) -> str:
    """``verification.md``: the report of ``verify_grid`` for a reader."""
    return "\n".join(
        [
            "# Exhaustive verification of the grid with safeguards",
            "",
            f"- variant: {report['variant']}",
            f"- cells checked: {report['cells_checked']} ({report['points_per_cell']} points each)",
            f"- cells failing (direction or speed limits): **{report['cells_failing']}**",
            f"- largest |heading| commanded after safeguards: "
            f"{report['max_abs_heading_deg']:.2f} deg",
            f"- cells whose stored action alone points against the swarm: "
            f"{report['cells_wrong_way_without_safeguards']}",
            "",
        ]
    )
