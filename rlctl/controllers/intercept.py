"""INTERCEPT: the time-optimal straight-swarm law, a strong hand-written member of the reference.

Relax the drone to any velocity u in the compliant half-disc {|u| <= v_max, u_x >= 0}
(swarm frame) and predict the set point flying straight at its current velocity v. The
reachable displacements after t seconds are t times that convex set, so the earliest join
is a straight line: the constant u = v - q / t with the smallest feasible t, q the gap to
the aim point (the set point, or a point on the swarm axis short of it). With
s = 1 / t, |v - s q| <= v_max holds for s in [0, s_max] (a quadratic) and u_x >= 0 for
s <= v_x / q_x when q_x > 0 (the set point is behind: no faster than the swarm backs).

The real drone also has v >= v_min, which cuts the half-disc to a half-annulus: when
|u*| < v_min (the drone ahead, losing ground at the swarm's full speed at +-90 deg, with
little lateral gap to close) u* is flown as a time-share of two v_min headings with the
same along-track part: the drone stays on one side until u* leaves the v_min circle on
the other (less a reversal's duration, pi v_min / a_lat_max, early), so it reverses once
(not a weave). Re-planned every step, so turns and speed errors are absorbed. A heading
change is commanded by at most ``max_swing`` at a time: the simulator turns the short
way, and past 180 deg (a reversal while the swarm turns) the short way points against
the swarm.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from rlctl.schema.control import ControlSpec
from rlctl.sim.physics import FlightLimits, normalize_command, wrap_angle

EDGE_DEG = 89.5
"""The largest |heading| from the swarm's INTERCEPT commands on its own (deg): 90 less
a margin for the swarm's turn within a step."""


def intercept_velocity(
    rel_pos: torch.Tensor,
    set_velocity: torch.Tensor,
    v_max: float,
    pull: float = 0.0,
    max_rate: float = math.inf,
) -> tuple[torch.Tensor, torch.Tensor]:
    """The relaxed problem's time-optimal constant velocity u* ``[N, 2]`` (swarm frame)
    and the time it takes to the aim point (s).

    ``rel_pos`` is drone minus set point. The aim point is ``pull`` metres from the set
    point along the swarm axis, on the drone's side: inside the end circle, with fewer
    lateral metres to fly. (Pulling it toward the drone along the line of sight would
    change nothing: u* depends on the direction of the gap only.) ``max_rate`` caps s:
    within ``1 / max_rate`` seconds of the aim point the law is PROPORTIONAL's
    u = v - max_rate q, which settles instead of arriving at v_max and overshooting.
    """
    along = rel_pos[..., 0]
    q = torch.stack((along - torch.sign(along) * along.abs().clamp(max=pull), rel_pos[..., 1]), -1)
    v = set_velocity
    qq = (q * q).sum(-1).clamp_min(1e-9)
    vq = (v * q).sum(-1)
    disc = (vq**2 - qq * ((v * v).sum(-1) - v_max**2)).clamp_min(0)
    s = (vq + disc.sqrt()) / qq  # |v - s q| = v_max
    backing = q[..., 0] > 0  # the set point is behind: u_x >= 0 binds first?
    s = torch.where(backing, torch.minimum(s, v[..., 0] / q[..., 0].clamp_min(1e-9)), s)
    s = s.clamp(max=max_rate)
    return v - s[..., None] * q, 1 / s.clamp_min(1e-9)


class Intercept(nn.Module):
    """``intercept_velocity`` flown: directly where |u*| >= v_min, time-shared below.

    ``aim`` (a fraction of ``end_distance``; 0 aims at the set point) is how far short of
    the set point it aims along the swarm axis; ``edge_deg`` is the largest |heading|
    relative to the swarm it commands; ``control.gain`` is the last seconds' PROPORTIONAL
    gain. Stateful (the time-share side): build one per batch of episodes, as the
    registry does.
    """

    def __init__(
        self,
        limits: FlightLimits,
        control: ControlSpec,
        end_distance: float,
        aim: float = 0.0,
        edge_deg: float = EDGE_DEG,
        max_swing_deg: float = 150.0,
    ):
        super().__init__()
        self.limits, self.pull, self.gain = limits, aim * end_distance, control.gain
        self.edge, self.swing = math.radians(edge_deg), math.radians(max_swing_deg)
        self.lead = math.pi * limits.v_min / limits.a_lat_max  # a reversal at v_min (s)
        self.side: torch.Tensor | None = None

    def forward(self, rel_pos, rel_heading, speed, set_velocity):
        lim = self.limits
        u, t_go = intercept_velocity(rel_pos, set_velocity, lim.v_max, self.pull, self.gain)
        mag = u.norm(dim=-1)
        if self.side is None or self.side.shape != mag.shape:
            self.side = torch.where(rel_pos[..., 1] > 0, -1.0, 1.0)
        # reverse a reversal's duration early: once the other side needs v_min * (1 - lead / t)
        direct = mag >= lim.v_min * (1 - self.lead / t_go.clamp_min(1e-3)).clamp_min(0)
        lateral = u[..., 1].abs() > 1e-3
        self.side = torch.where(direct & lateral, torch.sign(u[..., 1]), self.side)
        # time-share: a v_min heading with u*'s along-track part, on the current side
        shared = self.side * torch.acos((u[..., 0] / lim.v_min).clamp(0, 1))
        heading = torch.where(direct, torch.atan2(u[..., 1], u[..., 0]), shared)
        heading = heading.clamp(-self.edge, self.edge)
        swing = wrap_angle(heading - rel_heading).clamp(-self.swing, self.swing)
        heading = (rel_heading + swing).clamp(-self.edge, self.edge)
        cmd = torch.where(direct, mag, torch.full_like(mag, lim.v_min))
        return normalize_command(heading, cmd.clamp(lim.v_min, lim.v_max), lim)
