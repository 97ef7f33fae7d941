"""Hand-written controllers: PROPORTIONAL, PURSUIT and RANDOM.

Each is an ``nn.Module`` on physical keys of the env (swarm frame) that returns the
normalized action in [-1, 1]^2, so it is interchangeable with a trained actor and usable as
a TorchRL collector policy once wrapped in a ``TensorDictModule`` (``rlctl.policies.registry``).
"""

from __future__ import annotations

import math

import torch
from torch import nn

from rlctl.schema.control import ControlSpec
from rlctl.sim.physics import FlightLimits, compliant_cone, normalize_command

CONTROLLER_KEYS = ["rel_pos", "rel_heading", "speed", "set_velocity"]
"""The env keys every controller reads (swarm frame, physical units)."""


def proportional_command(
    rel_pos: torch.Tensor,
    set_velocity: torch.Tensor,
    limits: FlightLimits,
    control: ControlSpec,
) -> tuple[torch.Tensor, torch.Tensor]:
    """PROPORTIONAL in physical units: (heading relative to the swarm, speed).

    The desired velocity u = v_set - gamma * rel_pos is saturated to what the drone can fly:
    its along-track part is at least v_min (the drone cannot go slower), its heading stays in
    the compliant cone, its magnitude in [v_min, v_max].
    """
    u = set_velocity - control.gain * rel_pos
    ux = u[..., 0].clamp_min(limits.v_min)
    cone = compliant_cone(math.radians(control.cone_margin))
    heading = torch.atan2(u[..., 1], ux).clamp(-cone, cone)
    speed = torch.hypot(ux, u[..., 1]).clamp(limits.v_min, limits.v_max)
    return heading, speed


class Proportional(nn.Module):
    """``proportional_command`` as a controller module (normalized action out)."""

    def __init__(self, limits: FlightLimits, control: ControlSpec):
        super().__init__()
        self.limits, self.control = limits, control

    def forward(self, rel_pos, rel_heading, speed, set_velocity):
        heading, cmd_speed = proportional_command(rel_pos, set_velocity, self.limits, self.control)
        return normalize_command(heading, cmd_speed, self.limits)


class Pursuit(nn.Module):
    """Predictive pursuit: head for a point ahead of the set position, speed up when behind.

    It ignores the direction constraint on purpose: it is the paper's naive baseline.
    """

    def __init__(self, limits: FlightLimits, control: ControlSpec):
        super().__init__()
        self.limits, self.control = limits, control

    def forward(self, rel_pos, rel_heading, speed, set_velocity):
        aim = set_velocity * self.control.pursuit_lookahead - rel_pos
        heading = torch.atan2(aim[..., 1], aim[..., 0])
        along = self.limits.swarm_speed - self.control.pursuit_gain * rel_pos[..., 0]
        cmd_speed = along.clamp(self.limits.v_min, self.limits.v_max)
        return normalize_command(heading, cmd_speed, self.limits)


class RandomController(nn.Module):
    """Uniform random actions in [-1, 1]^2 from its own seeded generator."""

    def __init__(self, seed: int = 0):
        super().__init__()
        self.gen = torch.Generator().manual_seed(seed)

    def forward(self, rel_pos, rel_heading, speed, set_velocity):
        return torch.rand(*speed.shape, 2, generator=self.gen) * 2 - 1
