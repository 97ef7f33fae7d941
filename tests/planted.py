"""Planted strong strategies: hand-written, not members of the reference, flown against it
(tests/test_reference.py, tests/test_bounds.py, experiments/reference_check.py)."""

import math

import torch
from tensordict.nn import TensorDictModule
from torch import nn

from rlctl.controllers.baselines import proportional_command
from rlctl.sim.physics import normalize_command

KEYS = ["rel_pos", "rel_heading", "speed", "set_velocity"]


class Weave(nn.Module):
    """A planted strong strategy: behind or abeam the set point, head for it as
    PROPORTIONAL would but at full speed; ahead of it, weave at the cone edge at v_min,
    switching side when the lateral offset exceeds ``amplitude``."""

    def __init__(self, limits, edge_deg: float = 89.0, amplitude: float = 300.0):
        super().__init__()
        self.limits, self.edge, self.amplitude = limits, math.radians(edge_deg), amplitude
        self.side = None

    def forward(self, rel_pos, rel_heading, speed, set_velocity):
        lim = self.limits
        if self.side is None or self.side.shape != speed.shape:
            self.side = torch.where(rel_pos[:, 1] > 0, -1.0, 1.0)
        y = rel_pos[:, 1]
        self.side = torch.where(y > self.amplitude, -1.0, self.side)
        self.side = torch.where(y < -self.amplitude, 1.0, self.side)
        ahead = rel_pos[:, 0] > 0
        aim = torch.atan2(-rel_pos[:, 1], -rel_pos[:, 0]).clamp(-self.edge, self.edge)
        heading = torch.where(ahead, self.side * self.edge, aim)
        cmd = torch.where(
            ahead, torch.full_like(speed, lim.v_min), torch.full_like(speed, lim.v_max)
        )
        return normalize_command(heading, cmd, lim)


class FallBack(nn.Module):
    """A planted strategy, not a member: ahead, the cone edge at v_min, turning back once
    when a return at v_min just brings the drone onto the swarm axis by the time it has
    lost its along-track lead; behind or level, PROPORTIONAL."""

    def __init__(self, limits, control, end_distance: float):
        super().__init__()
        self.limits, self.control, self.aim = limits, control, 0.6 * end_distance
        self.reversal = math.pi * limits.v_min / limits.a_lat_max
        self.side = None

    def forward(self, rel_pos, rel_heading, speed, set_velocity):
        lim, x, y = self.limits, rel_pos[:, 0], rel_pos[:, 1]
        if self.side is None or self.side.shape != x.shape:
            self.side = torch.where(y > 0, -1.0, 1.0)
        t_go = ((x - self.aim) / set_velocity[:, 0].clamp_min(1.0)).clamp_min(1e-3)
        toward = self.side * -y > 0
        flip = ~toward & (y.abs() >= lim.v_min * (t_go - self.reversal))
        self.side = torch.where(flip, -self.side, self.side)
        lateral = (y.abs() / t_go).clamp(lim.v_min, lim.v_max)
        cmd = torch.where(toward & ~flip, lateral, torch.full_like(x, lim.v_min))
        heading, law_speed = proportional_command(rel_pos, set_velocity, lim, self.control)
        ahead = x > self.aim
        heading = torch.where(ahead, self.side * math.radians(89.5), heading)
        return normalize_command(heading, torch.where(ahead, cmd, law_speed), lim)


PLANTED = {
    "weave": lambda limits, control, end_distance: Weave(limits),
    "fall_back": FallBack,
}
"""name -> module factory ``(limits, control, end_distance)``."""


def planted_policy(name: str, limits, control, end_distance: float) -> TensorDictModule:
    """The planted strategy ``name`` as a collector policy on the controller keys."""
    module = PLANTED[name](limits, control, end_distance)
    return TensorDictModule(module, in_keys=KEYS, out_keys=["action"])
