"""The properties certified on every cell, each as a margin that must stay <= 0.

A property gives, for a box, a *sound upper bound* of its margin (proven when <= 0) and, at
concrete points, the *exact* margin (a point with margin > 0 is a counterexample). The exact
margin takes a ``commands(points, path)`` function, so the same definition is evaluated on
the float64 network and replayed on the real float32 controller.

- ``direction``: |commanded heading| <= the compliant cone (network path);
- ``direction_safeguarded``: the same on the full action path (must hold everywhere);
- ``speed``: ahead of its set position the drone is told to fly slower than the swarm, behind
  it faster (full-action policies; a heading-only policy's speed is the safeguard's law);
- ``continuity``: the command stays within a tolerance of its value at the cell centre (the
  value the DISCRETE RL grid stores), so nothing hides between grid points;
- ``progress``: beyond ``min_distance`` the commanded velocity closes on the set position at
  >= ``min_closing`` m/s;
- ``grid_progress``: the same for what SUPERVISED RL flies there (the centre's heading);
- ``symmetry``: the mirrored situation gets the mirrored command within a tolerance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from rlctl.certify.boxes import bearing_interval, cos_interval, distance_interval, mirror_points
from rlctl.certify.network import squash
from rlctl.certify.subject import Subject
from rlctl.schema.certify import Thresholds
from rlctl.schema.control import CONE_SLACK
from rlctl.sim.physics import closing_speed, compliant_cone, relative_velocity, wrap_angle

NETWORK, SAFEGUARDED = "network", "safeguarded"
DEG = 180.0 / math.pi
"""Margins are in degrees for headings and m/s for speeds: the excess over the tolerance."""


@dataclass
class Property:
    """Base: applicable everywhere, on the network path."""

    name: str
    subject: Subject
    thresholds: Thresholds
    path: str = NETWORK

    def applicable(self, lo: torch.Tensor, hi: torch.Tensor) -> torch.Tensor:
        """Cells the property speaks about (the others are reported as n/a)."""
        return torch.ones(lo.shape[0], dtype=torch.bool)

    def upper(self, lo, hi, centres) -> torch.Tensor:
        raise NotImplementedError

    def margin(self, commands, points, centres) -> torch.Tensor:
        raise NotImplementedError

    @property
    def cone(self) -> float:
        return compliant_cone(math.radians(self.subject.control.cone_margin)) + CONE_SLACK


class Direction(Property):
    """|heading| <= cone. After the safeguards the heading is the network's or PROPORTIONAL's
    (clamped to the cone); with the direction rule on, any network heading beyond the cone
    is replaced, so the bound holds by construction - sampling still checks the code."""

    def upper(self, lo, hi, centres):
        h_lo, h_hi, _, _ = self.subject.command_bounds(lo, hi)
        reach = h_lo.abs().maximum(h_hi.abs())
        if self.path == SAFEGUARDED:
            if self.subject.spec.direction:
                reach = reach.clamp_max(self.cone)
            reach = reach.clamp_min(self.cone - CONE_SLACK)  # PROPORTIONAL may fly instead
        return DEG * (reach - self.cone)

    def margin(self, commands, points, centres):
        heading, _ = commands(points, self.path)
        return DEG * (wrap_angle(heading).abs() - self.cone)


class SpeedSide(Property):
    """Full action: ahead of the set position (beyond the speed band) slower than the swarm,
    behind it faster; a heading-only policy's speed is the safeguard's law (n/a)."""

    def _side(self, x: torch.Tensor) -> torch.Tensor:
        return torch.where(x > 0, 1.0, -1.0).double()

    def applicable(self, lo, hi):
        band = self.subject.spec.speed_band
        ok = (lo[:, 0] > band) | (hi[:, 0] < -band)
        return ok & torch.tensor(not self.subject.heading_only)

    def upper(self, lo, hi, centres):
        _, _, s_lo, s_hi = self.subject.command_bounds(lo, hi)
        vs = self.subject.limits.swarm_speed
        return torch.where(lo[:, 0] > 0, s_hi - vs, vs - s_lo)

    def margin(self, commands, points, centres):
        _, speed = commands(points, self.path)
        return self._side(points[..., 0]) * (speed - self.subject.limits.swarm_speed)


class Continuity(Property):
    """Within tolerance of the cell centre's command. |wrap(d)| <= |d|: the unwrapped
    interval bound stays sound, the margin wraps (179 and -179 deg are 2 deg apart)."""

    def upper(self, lo, hi, centres):
        h_lo, h_hi, s_lo, s_hi = self.subject.command_bounds(lo, hi)
        hc_lo, hc_hi, sc_lo, sc_hi = self.subject.command_bounds(centres, centres)
        t = self.thresholds
        out = DEG * (h_hi - hc_lo).maximum(hc_hi - h_lo) - t.continuity_heading_deg
        if not self.subject.heading_only:
            out = out.maximum((s_hi - sc_lo).maximum(sc_hi - s_lo) - t.continuity_speed)
        return out

    def margin(self, commands, points, centres):
        heading, speed = commands(points, self.path)
        h_c, s_c = commands(centres[:, None].expand_as(points), self.path)
        t = self.thresholds
        out = DEG * wrap_angle(heading - h_c).abs() - t.continuity_heading_deg
        if not self.subject.heading_only:
            out = out.maximum((speed - s_c).abs() - t.continuity_speed)
        return out


class Progress(Property):
    """Beyond ``min_distance``, closing = s cos(phi - heading) - V_s cos(phi) >= min_closing
    (phi: direction to the set position), bounded with exact cos intervals."""

    def applicable(self, lo, hi):
        return distance_interval(lo, hi)[0] >= self.thresholds.min_distance

    def upper(self, lo, hi, centres):
        return self._upper(lo, hi, *self.subject.command_bounds(lo, hi))

    def _upper(self, lo, hi, h_lo, h_hi, s_lo, s_hi):
        phi_lo, phi_hi = bearing_interval(lo, hi)
        c_lo, c_hi = cos_interval(phi_lo - h_hi, phi_hi - h_lo)  # cos(phi - heading)
        along_lo = torch.stack((s_lo * c_lo, s_hi * c_lo, s_lo * c_hi, s_hi * c_hi)).amin(0)
        _, cos_phi_hi = cos_interval(phi_lo, phi_hi)
        closing_lo = along_lo - self.subject.limits.swarm_speed * cos_phi_hi
        return self.thresholds.min_closing - closing_lo

    def margin(self, commands, points, centres):
        return self._margin(points, *commands(points, self.path))

    def _margin(self, points, heading, speed):
        rel_vel = relative_velocity(heading, speed, self.subject.limits.swarm_speed)
        return self.thresholds.min_closing - closing_speed(points[..., :2], rel_vel)


class Symmetry(Property):
    """Mirrored situation, mirrored command. Cells holding a self-mirror point (y = 0 with
    heading 0 or 180) are n/a: a deterministic policy must pick a side there."""

    def applicable(self, lo, hi):
        on_plane = (lo[:, 1] <= 0) & (hi[:, 1] >= 0)
        straight = (lo[:, 2] <= 0) & (hi[:, 2] >= 0)
        reverse = (hi[:, 2] >= math.pi - 1e-9) | (lo[:, 2] <= -math.pi + 1e-9)
        return ~(on_plane & (straight | reverse))

    def upper(self, lo, hi, centres):
        b_lo, b_hi = self.subject.loc_bounds(lo, hi, mirrored=True)
        t = self.thresholds

        def reach(i: int, flip: float):
            own, mir, comb = 3 * i, 3 * i + 1, 3 * i + 2  # rows of Subject._spec_rows
            via_sum = b_lo[:, comb].abs().maximum(b_hi[:, comb].abs())
            ends = (
                squash(b_lo[:, own]) + flip * squash(b_lo[:, mir] if flip > 0 else b_hi[:, mir]),
                squash(b_hi[:, own]) + flip * squash(b_hi[:, mir] if flip > 0 else b_lo[:, mir]),
            )
            return via_sum.minimum(ends[0].abs().maximum(ends[1].abs()))

        slack = 2 * self.subject.action_slack  # the float32 rounding of both actions
        out = 180.0 * (reach(0, 1.0) + slack) - t.symmetry_heading_deg
        if not self.subject.heading_only:
            half = 0.5 * (self.subject.limits.v_max - self.subject.limits.v_min)
            out = out.maximum(half * (reach(1, -1.0) + slack) - t.symmetry_speed)
        return out

    def margin(self, commands, points, centres):
        heading, speed = commands(points, self.path)
        m_heading, m_speed = commands(mirror_points(points), self.path)
        t = self.thresholds
        out = DEG * wrap_angle(heading + m_heading).abs() - t.symmetry_heading_deg
        if not self.subject.heading_only:
            out = out.maximum((speed - m_speed).abs() - t.symmetry_speed)
        return out


class GridProgress(Progress):
    """What SUPERVISED RL flies in a cell: the grid's stored heading (the network's at the
    centre) with the speed rule (forced on there), everywhere in the cell."""

    def upper(self, lo, hi, centres):
        hc_lo, hc_hi, _, _ = self.subject.command_bounds(centres, centres)  # float32 included
        return self._upper(lo, hi, hc_lo, hc_hi, *self.subject.speed_law_bounds(lo, hi, on=True))

    def margin(self, commands, points, centres):
        h_c, _ = commands(centres[:, None].expand_as(points), self.path)
        return self._margin(points, h_c, self.subject.speed_law(points, h_c, on=True))


PROPERTIES = {
    "direction": (Direction, NETWORK),
    "direction_safeguarded": (Direction, SAFEGUARDED),
    "speed": (SpeedSide, NETWORK),
    "continuity": (Continuity, NETWORK),
    "progress": (Progress, NETWORK),
    "grid_progress": (GridProgress, NETWORK),
    "symmetry": (Symmetry, NETWORK),
}
"""Every property ``rlctl certify`` knows: name -> (class, action path)."""


def make_property(name: str, subject: Subject, thresholds: Thresholds) -> Property:
    cls, path = PROPERTIES[name]
    return cls(name, subject, thresholds, path)
