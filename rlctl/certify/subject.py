"""The policy as the certifier sees it: commands at points, sound command bounds over boxes.

Two paths, each exact in float64 and also replayable through the real controller:

- **network**: the network's own heading; the speed is the network's (full action) or, for a
  heading-only policy, the speed safeguard's law, which is what sets its speed;
- **safeguarded**: the whole action path with every safeguard of ``control``/``spec``.

Commands are judged in a straight swarm (set point velocity (V_s, 0)), as ``rlctl analyze``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import torch

from rlctl.certify.bounds import SLACK, chunked_bounds
from rlctl.certify.boxes import MIRROR, observation_bounds, observe
from rlctl.certify.network import Mlp, siamese, squash
from rlctl.controllers.baselines import straight_swarm_inputs
from rlctl.controllers.safeguards import apply_safeguards
from rlctl.schema.control import ControlSpec, SafeguardSpec
from rlctl.sim.physics import FlightLimits, denormalize_action

ACTION_SLACK = 2e-6
"""Default widening of a squashed action bound (float32 tanh rounds by ~1e-7 near +-1)."""


@dataclass
class Subject:
    """A trained mean network with the action path and physics it was trained with."""

    net: Mlp
    act_dim: int
    limits: FlightLimits
    control: ControlSpec
    spec: SafeguardSpec
    distance_scale: float
    slack: float = SLACK
    """Widening of every loc bound: ``SLACK`` plus the float32 actor's measured loc error."""
    action_slack: float = ACTION_SLACK
    """Widening of every squashed action bound: the float32 rounding of tanh near +-1 and
    the actor's measured action error."""
    mirrored: Mlp = field(init=False)

    def __post_init__(self):
        self.mirrored = siamese(self.net, MIRROR)

    @property
    def heading_only(self) -> bool:
        return self.act_dim == 1

    def _set_velocity(self, points: torch.Tensor) -> torch.Tensor:
        v = torch.zeros(*points.shape[:-1], 2, dtype=points.dtype)
        v[..., 0] = self.limits.swarm_speed
        return v

    def speed_law(self, points: torch.Tensor, heading: torch.Tensor, on: bool | None = None):
        """The speed safeguard's speed (v_min ahead, v_max behind, PROPORTIONAL in the band);
        the padded mid speed when it is off (``on`` None: as ``safeguards.speed`` says)."""
        on = self.spec.speed if on is None else on
        only_speed = replace(self.spec, speed=on, direction=False, convergence=False)
        mid = torch.full_like(heading, 0.5 * (self.limits.v_min + self.limits.v_max))
        _, speed, _ = apply_safeguards(
            points[..., :2], points[..., 2], self._set_velocity(points), heading, mid,
            self.limits, self.control, only_speed,
        )  # fmt: skip
        return speed

    def speed_law_bounds(self, lo, hi, on: bool | None = None):
        """Sound (lower, upper) of ``speed_law`` over boxes (PROPORTIONAL's is in the limits)."""
        lim, band = self.limits, self.spec.speed_band
        if not (self.spec.speed if on is None else on):
            mid = torch.full_like(lo[:, 0], 0.5 * (lim.v_min + lim.v_max))
            return mid, mid
        s_lo = torch.where(hi[:, 0] < -band, lim.v_max, lim.v_min).double()
        s_hi = torch.where(lo[:, 0] > band, lim.v_min, lim.v_max).double()
        return s_lo, s_hi

    def from_action(self, action: torch.Tensor, points: torch.Tensor):
        """(heading, speed) of a [-1, 1] action; heading-only: the speed law's speed."""
        if self.heading_only:
            heading = action[..., 0] * math.pi
            return heading, self.speed_law(points, heading)
        return denormalize_action(action, self.limits)

    def commands(self, points: torch.Tensor):
        """The network path's exact (heading, speed) at points ``[..., 3]``."""
        loc = self.net.forward(observe(points, self.distance_scale))[..., : self.act_dim]
        return self.from_action(squash(loc), points)

    def safeguarded(self, heading, speed, points):
        """The safeguards applied to a command, exactly as the action path applies them."""
        safe_h, safe_s, _ = apply_safeguards(
            points[..., :2],
            points[..., 2],
            self._set_velocity(points),
            heading,
            speed,
            self.limits,
            self.control,
            self.spec,
        )
        return safe_h, safe_s

    def loc_bounds(self, lo, hi, mirrored: bool = False):
        """Sound bounds of loc (``[L, act_dim]``), or of the siamese rows (see below)."""
        o_lo, o_hi = observation_bounds(lo, hi, self.distance_scale)
        net = self.mirrored if mirrored else self.net
        return chunked_bounds(net, o_lo, o_hi, self._spec_rows(mirrored), self.slack)

    def _spec_rows(self, mirrored: bool) -> torch.Tensor:
        """Rows: loc_i, or for the siamese net (loc_i, loc'_i, loc_i +- loc'_i) per action."""
        width = self.net.out_features * (2 if mirrored else 1)
        rows = []
        for i in range(self.act_dim):
            rows.append(torch.eye(width, dtype=torch.float64)[i])
            if mirrored:
                j = self.net.out_features + i
                rows.append(torch.eye(width, dtype=torch.float64)[j])
                sign = 1.0 if i == 0 else -1.0  # mirrored heading flips, speed does not
                rows.append(rows[-2] + sign * rows[-1])
        return torch.stack(rows)

    def command_bounds(self, lo, hi):
        """Sound (heading lo, heading hi, speed lo, speed hi) of the network path on boxes."""
        l_lo, l_hi = self.loc_bounds(lo, hi)
        a_lo, a_hi = squash(l_lo) - self.action_slack, squash(l_hi) + self.action_slack
        h_lo, h_hi = math.pi * a_lo[:, 0], math.pi * a_hi[:, 0]
        lim = self.limits
        if not self.heading_only:
            mid, half = 0.5 * (lim.v_min + lim.v_max), 0.5 * (lim.v_max - lim.v_min)
            return (
                h_lo,
                h_hi,
                mid + half * a_lo[:, 1],
                mid + half * a_hi[:, 1],
            )
        return (h_lo, h_hi, *self.speed_law_bounds(lo, hi))


def replayed_commands(subject: Subject, controller, points: torch.Tensor, safeguarded: bool):
    """(heading, speed) the real controller (float32 TensorDict path) commands at points."""
    flat = points.reshape(-1, 3)
    with torch.no_grad():
        action = controller(
            straight_swarm_inputs(flat[:, :2], flat[:, 2], subject.limits.swarm_speed)
        )["action"].double()
    if safeguarded:
        heading, speed = denormalize_action(action, subject.limits)
    else:
        heading, speed = subject.from_action(action, flat)
    return heading.reshape(points.shape[:-1]), speed.reshape(points.shape[:-1])
