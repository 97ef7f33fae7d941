"""``optimal``: the physical-limit reference, a sampling-based MPC over the true dynamics.

Not a flight controller: an upper reference for approach speeds. At every control step it
rolls out, for every env at once, ``candidates`` command plans over ``horizon`` steps with
``physics.integrate`` (the simulator's own sub-stepped dynamics, limits and all), keeps the
plan that joins soonest (or, if none joins within the horizon, ends closest in time-to-go
units), and flies its first command. Plans are two constant (heading, speed) segments with
compliant headings (|heading| <= 90 deg), plus PROPORTIONAL's own rollout and the previous
best plan shifted by a step (so the reference is never worse than either). The swarm is
predicted straight at its current velocity over the horizon: exact on straights and
single-drone catch-ups, approximate in turns.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from rlctl.controllers.baselines import proportional_command
from rlctl.schema.control import ControlSpec, OptimalSpec
from rlctl.sim.physics import integrate, normalize_command


class Optimal(nn.Module):
    """The MPC reference; ``end_distance`` is the scenario's join distance (m)."""

    def __init__(self, limits, control: ControlSpec, end_distance: float, spec=None, seed=0):
        super().__init__()
        self.limits, self.control, self.spec = limits, control, spec or OptimalSpec()
        self.end_distance = end_distance
        self.gen = torch.Generator().manual_seed(seed)
        self.previous: tuple[torch.Tensor, torch.Tensor] | None = None

    def _plans(self, n: int) -> tuple[torch.Tensor, torch.Tensor]:
        """Headings and speeds ``[n, K, H]`` of K random two-segment plans per env."""
        k, h, lim = self.spec.candidates, self.spec.horizon, self.limits
        cone = math.radians(self.spec.max_heading)
        u = torch.rand(n, k, 5, generator=self.gen)
        psi = (2 * u[..., :2] - 1) * cone
        psi = torch.where(u[..., 2:4] < 0.25, torch.sign(psi) * cone, psi)  # edges often
        speed = torch.where(u[..., 2:4] < 0.5, lim.v_min, lim.v_max)
        switch = (u[..., 4] * h).long()[..., None]
        first = torch.arange(h)[None, None, :] < switch
        heading = torch.where(first, psi[..., :1], psi[..., 1:2])
        return heading, torch.where(first, speed[..., :1], speed[..., 1:2])

    @torch.no_grad()
    def forward(self, rel_pos, rel_heading, speed, set_velocity):
        """Normalized first command of each env's best plan; inputs ``[N]`` / ``[N, 2]``.

        Stateful: the best plan seeds the next call while the batch size stays ``N``, so build one
        module per batch of episodes (the registry does).
        """
        n, lim = rel_pos.shape[0], self.limits
        headings, speeds = self._plans(n)
        if self.previous is not None and self.previous[0].shape[0] == n:
            prev_h, prev_v = (torch.cat((p[:, 1:], p[:, -1:]), dim=1) for p in self.previous)
            headings[:, 0], speeds[:, 0] = prev_h, prev_v
        k, h = headings.shape[1], headings.shape[2]
        x = rel_pos[:, None, 0].expand(n, k).clone()
        y = rel_pos[:, None, 1].expand(n, k).clone()
        psi = rel_heading[:, None].expand(n, k).clone()
        v = speed[:, None].expand(n, k).clone()
        zero = torch.zeros(n, k)
        vel = set_velocity[:, None, :].expand(n, k, 2)
        cost = torch.full((n, k), math.inf)
        prop_h = torch.empty(n, h)
        prop_v = torch.empty(n, h)
        for t in range(h):
            # the last candidate flies PROPORTIONAL's rule along its own rollout
            ph, pv = proportional_command(
                torch.stack((x[:, -1], y[:, -1]), -1), set_velocity, lim, self.control
            )
            prop_h[:, t], prop_v[:, t] = ph, pv
            headings[:, -1, t], speeds[:, -1, t] = ph, pv
            wx, wy, psi, v, _ = integrate(
                x, y, psi, v, zero, zero, headings[..., t], speeds[..., t], lim
            )
            x, y = wx - vel[..., 0] * lim.dt, wy - vel[..., 1] * lim.dt
            joined = torch.hypot(x, y) <= self.end_distance
            cost = torch.where(joined & cost.isinf(), float(t + 1), cost)
        to_go = h + torch.hypot(x, y) / math.hypot(lim.swarm_speed, lim.v_max)  # lower bound
        cost = torch.where(cost.isinf(), to_go, cost)
        best = cost.argmin(dim=1)
        rows = torch.arange(n)
        self.previous = (headings[rows, best], speeds[rows, best])
        return normalize_command(headings[rows, best, 0], speeds[rows, best, 0], lim)
