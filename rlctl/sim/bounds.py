"""A certified lower bound on the time to join, per episode, from its initial state and plan.

The relaxation: at every instant the drone's velocity lies in the compliant half-disc
H(t) = {w : |w| <= v_max, w . e_s(t) >= 0} (e_s the swarm heading; v >= v_min, the
acceleration and turn-rate limits and the initial heading and speed are dropped, so
every compliant trajectory of the simulator is also a trajectory of the relaxation). The
drone's displacement after t seconds then lies in the convex set S(t) = integral of H,
whose support function is the integral of H's: for a unit direction u at angle phi to
e_s, h_H(u) = v_max if |phi| <= 90 deg, else v_max |sin phi| (the ends of the diameter).

The drone can be within ``end_distance`` r of the set point at time t only if no
direction u separates them: u . (x_set(t) - x_0) - r <= h_S(t)(u) for every u. Any u that
violates this proves the drone cannot have joined at t, so checking finitely many
directions gives a bound that is sound (never above the true minimum), only less tight.
Over one control step the swarm heading sweeps a short arc; the largest h_H over the arc
is at one of its ends (h_H is constant on one half-circle and |sin|-shaped on the other),
so summing the larger end value per step over-estimates h_S: still sound.

Straight swarm, set point dead ahead: (d_0 - r) / (v_max - V_s); dead behind:
(d_0 - r) / V_s (weaving at +-90 deg), the bounds of ``../shared/notes.md``.
"""

from __future__ import annotations

import math

import torch

from rlctl.sim.physics import FlightLimits, advance_swarm, wrap_angle
from rlctl.sim.swarm import turn_rate

DIRECTIONS = 256
"""Separating directions tried (uniform on the circle)."""
SLACK = 1.0
"""Metres of separation always ignored (on top of the float32 allowance below)."""
F32_EPS = float(torch.finfo(torch.float32).eps)


def _support(phi: torch.Tensor, v_max: float) -> torch.Tensor:
    """h_H(u) for u at angle ``phi`` to the swarm heading."""
    phi = wrap_angle(phi)
    return torch.where(phi.abs() <= math.pi / 2, v_max, v_max * torch.sin(phi).abs())


@torch.no_grad()
def join_time_lower_bound(
    state: dict[str, torch.Tensor],
    seg_end: torch.Tensor,
    seg_rate: torch.Tensor,
    limits: FlightLimits,
    end_distance: float,
    max_steps: int,
) -> torch.Tensor:
    """Seconds ``[N]`` (float64) before which no compliant controller can have joined; inf
    if even the relaxation cannot join within ``max_steps`` control steps.

    ``state`` is the env's state at reset (world frame: x, y, swarm_x, swarm_y,
    swarm_heading, off_x, off_y, time); joins are checked at control-step ends, as in the
    env. The swarm and the set point are replayed in float32 exactly as the env moves them
    (their path does not depend on the controller); the drone's float32 rounding, up to
    half an ulp of its coordinates per sub-step, is allowed for on top of ``SLACK``.
    """
    dt, sub = limits.dt, limits.substeps
    x0, y0 = state["x"].double(), state["y"].double()
    sx, sy, sh, time = state["swarm_x"], state["swarm_y"], state["swarm_heading"], state["time"]
    ox, oy = state["off_x"], state["off_y"]
    # directions in the initial swarm frame: along and across the swarm are among them
    f64 = {"dtype": torch.float64, "device": x0.device}
    grid = torch.arange(DIRECTIONS, **f64) * (2 * math.pi / DIRECTIONS)
    theta = sh.double()[:, None] + grid
    ux, uy = torch.cos(theta), torch.sin(theta)
    n = x0.shape[0]
    support = torch.zeros(n, DIRECTIONS, **f64)
    bound = torch.full((n,), math.inf, **f64)
    open_ = torch.ones(n, dtype=torch.bool, device=x0.device)
    reach = torch.maximum(x0.abs(), y0.abs())
    for k in range(1, max_steps + 1):
        rate = turn_rate(seg_end, seg_rate, time)
        new_sx, new_sy, new_sh = advance_swarm(sx, sy, sh, rate, limits.swarm_speed, dt)
        new_sh = wrap_angle(new_sh)
        before = _support(theta - sh.double()[:, None], limits.v_max)
        after = _support(theta - new_sh.double()[:, None], limits.v_max)
        support += torch.maximum(before, after) * dt
        sx, sy, sh, time = new_sx, new_sy, new_sh, time + dt
        c, s = torch.cos(sh), torch.sin(sh)
        dx = (sx + c * ox - s * oy).double() - x0  # the env's own float32 set point
        dy = (sy + s * ox + c * oy).double() - y0
        magnitude = reach + limits.v_max * k * dt
        drift = 2 * k * sub * F32_EPS * (magnitude + limits.v_max * dt / sub)
        gap = dx[:, None] * ux + dy[:, None] * uy - end_distance - SLACK - drift[:, None]
        reachable = (gap <= support).all(-1)
        newly = reachable & open_
        bound = torch.where(newly, k * dt, bound)
        open_ &= ~reachable
        if not open_.any():
            break
    return bound
