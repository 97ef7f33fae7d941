"""``optimal``: a sampling-based MPC over the true dynamics, a member of the ``reference``.

Not a flight controller: it knows the swarm's current turn rate and flies the best of its
sampled plans. At every control step it
rolls out, for every env at once, ``candidates`` command plans over ``horizon`` steps with
``physics.integrate`` (the simulator's own sub-stepped dynamics, limits and all), keeps the
plan that joins soonest (or, if none joins within the horizon, ends closest in time-to-go
units), and flies its first command. Plans are two constant (heading, speed) segments with
compliant headings (|heading| <= 90 deg), plus PROPORTIONAL's own rollout and the previous
best plan shifted by a step (so it is never worse than either over its horizon). The swarm is
predicted turning at its current rate (``swarm_rate``, the plan segment in force): exact
until the segment ends; a plan that breaks the direction constraint in its rollout is
never chosen over one that does not (predicting the swarm straight, the 89.5 deg plans
broke it in tight turns).

Only the episodes still flying (``done`` false) are planned; a finished one is sent along
the swarm at the swarm's speed. (Without auto-reset ``done`` is not sticky: an ended
episode that drifts out of its end test is planned again, from its last plan; it counts
for nothing.) The MPC is the costliest controller of ``rlctl eval``, and half of a
batch's rows have finished, on average over its steps, at the default settings.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from rlctl.controllers.baselines import (
    CONTROLLER_KEYS,
    EPISODE_KEYS,
    proportional_command,
    step_keys,
)
from rlctl.schema.control import ControlSpec, OptimalSpec
from rlctl.sim.physics import advance_swarm, integrate, normalize_command
from rlctl.sim.random import uniform
from rlctl.sim.scenario import ScenarioSpec


class Optimal(nn.Module):
    """The MPC; a plan joins as the scenario's episodes do: within its end distance and,
    where the scenario sets a speed tolerance, at the swarm's velocity within it."""

    in_keys = [*CONTROLLER_KEYS, "swarm_rate", *EPISODE_KEYS, "done"]

    def __init__(self, limits, control: ControlSpec, scenario: ScenarioSpec, spec=None, seed=0):
        super().__init__()
        self.limits, self.control, self.spec = limits, control, spec or OptimalSpec()
        self.end_distance = scenario.end_distance
        tolerance = scenario.speed_tolerance
        self.speed_error = math.inf if tolerance is None else tolerance * limits.swarm_speed
        self.seed = seed
        self.previous: tuple[torch.Tensor, torch.Tensor] | None = None

    def _plans(self, keys: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Headings and speeds ``[n, K, H]`` of K random two-segment plans per env."""
        n, k, h, lim = keys.shape[0], self.spec.candidates, self.spec.horizon, self.limits
        cone = math.radians(self.spec.max_heading)
        u = uniform(keys, "plans", k * 5).reshape(n, k, 5)
        psi = (2 * u[..., :2] - 1) * cone
        psi = torch.where(u[..., 2:4] < 0.25, torch.sign(psi) * cone, psi)  # edges often
        speed = torch.where(u[..., 2:4] < 0.5, lim.v_min, lim.v_max)
        switch = (u[..., 4] * h).long()[..., None]
        first = torch.arange(h, device=keys.device)[None, None, :] < switch
        heading = torch.where(first, psi[..., :1], psi[..., 1:2])
        return heading, torch.where(first, speed[..., :1], speed[..., 1:2])

    @torch.no_grad()
    def forward(
        self, rel_pos, rel_heading, speed, set_velocity, swarm_rate, episode, step_count, done
    ):
        """Normalized first command of each flying env's best plan; inputs ``[N]`` / ``[N, 2]``.

        Stateful: the best plan seeds the next call while the batch size stays ``N``, so build one
        module per batch of episodes (the registry does). The plans and rollouts of a row do
        not depend on the other rows, so planning only the flying ones changes no bit of theirs.
        """
        n, lim = rel_pos.shape[0], self.limits
        if self.previous is not None and self.previous[0].shape[0] != n:
            self.previous = None
        rows = (~done.reshape(n)).nonzero().squeeze(1)
        headings, speeds = self._plans(step_keys(self.seed, episode[rows], step_count[rows]))
        if self.previous is None:
            self.previous = (
                headings.new_zeros(n, self.spec.horizon),
                speeds.new_zeros(n, self.spec.horizon),
            )
        else:  # the previous best plan, shifted by a step
            for plan, previous in zip((headings, speeds), self.previous, strict=True):
                plan[:, 0] = torch.cat((previous[rows, 1:], previous[rows, -1:]), dim=1)
        h = headings.shape[2]
        inputs = (rel_pos[rows], rel_heading[rows], speed[rows], swarm_rate[rows])
        cost, end_gap = self._rollouts(*inputs, set_velocity, rows, headings, speeds)
        to_go = h + end_gap / math.hypot(lim.swarm_speed, lim.v_max)  # lower bound
        cost = torch.where(cost.isinf(), to_go, cost)
        best = cost.argmin(dim=1)
        picked = torch.arange(len(rows), device=rel_pos.device), best
        for previous, plan in zip(self.previous, (headings, speeds), strict=True):
            previous[rows] = plan[picked]
        heading = headings.new_zeros(n).index_put((rows,), headings[picked][:, 0])
        cmd_speed = speeds.new_full((n,), lim.swarm_speed).index_put((rows,), speeds[picked][:, 0])
        return normalize_command(heading, cmd_speed, lim)

    def _rollouts(self, rel_pos, rel_heading, speed, rate, set_velocity, rows, headings, speeds):
        """Fly every plan ``[n, K, H]`` of the envs ``rows`` in the frame of the swarm now, with
        the swarm turning at its current ``rate``: the set point rides its circle, the commands
        are relative to the turning swarm. Returns (join step or inf; inf for a plan that
        breaks the direction constraint and nothing else is left, 1e9) and the distance at
        the end.

        The last plan is rewritten on the fly: PROPORTIONAL's rule along its own rollout.
        ``set_velocity`` is every env's: what reads it runs on all rows, as ``atan2`` and
        ``norm`` round a row by its place in the tensor.
        """
        lim = self.limits
        n, k, h = headings.shape
        x = rel_pos[:, None, 0].expand(n, k).clone()
        y = rel_pos[:, None, 1].expand(n, k).clone()
        psi = rel_heading[:, None].expand(n, k).clone()
        v = speed[:, None].expand(n, k).clone()
        # The swarm and the set point move alike under every plan: one column, broadcast.
        rate = rate[:, None]
        swarm, sp_x, sp_y = (torch.zeros_like(rate) for _ in range(3))
        sp_dir = torch.atan2(set_velocity[:, 1], set_velocity[:, 0])[rows, None]
        sp_speed = set_velocity.norm(dim=-1)[rows, None]
        everyone = set_velocity.new_zeros(set_velocity.shape)  # contiguous, as a stack is
        cost = torch.full_like(x, math.inf)
        broke = torch.zeros_like(x, dtype=torch.bool)
        for t in range(h):
            c, s = torch.cos(swarm[:, 0]), torch.sin(swarm[:, 0])
            gx, gy = x[:, -1] - sp_x[:, 0], y[:, -1] - sp_y[:, 0]
            everyone[rows] = torch.stack((c * gx + s * gy, c * gy - s * gx), -1)  # swarm frame
            ph, pv = proportional_command(everyone, set_velocity, lim, self.control)
            headings[:, -1, t], speeds[:, -1, t] = ph[rows], pv[rows]
            x, y, psi, v, violation = integrate(
                x, y, psi, v, swarm, rate, headings[..., t], speeds[..., t], lim
            )
            sp_x, sp_y, sp_dir = advance_swarm(sp_x, sp_y, sp_dir, rate, sp_speed, lim.dt)
            swarm = swarm + rate * lim.dt
            broke |= violation
            rel = psi - swarm  # the env's join test: distance and speed error
            speed_error = torch.hypot(v * torch.cos(rel) - lim.swarm_speed, v * torch.sin(rel))
            joined = (torch.hypot(x - sp_x, y - sp_y) < self.end_distance) & ~broke
            joined &= speed_error < self.speed_error
            cost = torch.where(joined & cost.isinf(), float(t + 1), cost)
        gap = torch.where(broke, 1e9, torch.hypot(x - sp_x, y - sp_y))
        return cost, gap
