"""Closed-loop reachability: for how many control steps is a cell proven to stay compliant?

From a box of initial situations (a cell, any speed in [v_min, v_max]) the set of states the
drone can reach under the network's own command (``Subject.command_bounds``, the network
path) and the sub-stepped dynamics of ``rlctl.sim.physics.integrate`` is over-approximated
by a box per control step (interval arithmetic, straight swarm). A box whose heading
interval may leave [-90, 90] deg at any sub-step ends the horizon: the cell is proven to
fly ``horizon`` steps without a direction violation. ``dynamics_only`` is the horizon the
turn-rate limit alone gives (any command), so the network's share is the difference.
"""

from __future__ import annotations

import math
import time

import torch

from rlctl.certify.boxes import cos_interval, sin_interval, split_widest
from rlctl.certify.subject import Subject
from rlctl.sim.physics import braking

LIMIT = math.pi / 2 - 1e-5
"""|heading| proven below this: a rounding margin for the float32 simulator."""


def _new_speed(v, cmd, limits, h):
    """Speed after a sub-step; ``clamp(cmd, v - b h, v + a h)`` clamped is monotone in both
    (b: ``braking``)."""
    up, down = limits.a_max * h, braking(limits) * h
    return torch.minimum(torch.maximum(cmd, v - down), v + up).clamp(limits.v_min, limits.v_max)


def _substep(state, cmd, limits, h):
    """One sub-step of ``step_limits`` and the position update, on intervals."""
    (x_lo, x_hi), (y_lo, y_hi), (t_lo, t_hi), (v_lo, v_hi) = state
    (hc_lo, hc_hi), (sc_lo, sc_hi) = cmd
    nv_lo, nv_hi = _new_speed(v_lo, sc_lo, limits, h), _new_speed(v_hi, sc_hi, limits, h)
    m_lo = limits.a_lat_max * h / torch.maximum(v_hi, nv_hi)  # smallest turn allowance
    m_hi = limits.a_lat_max * h / torch.maximum(v_lo, nv_lo)
    plain = (hc_lo - t_hi >= -math.pi) & (hc_hi - t_lo < math.pi)  # wrap(cmd - theta) = identity
    # theta' = clamp(cmd, theta - m, theta + m): monotone in cmd and theta
    nt_lo = torch.maximum(t_lo - m_hi, torch.minimum(hc_lo, t_lo + m_lo))
    nt_hi = torch.minimum(t_hi + m_hi, torch.maximum(hc_hi, t_hi - m_lo))
    nt_lo = torch.where(plain, nt_lo, t_lo - m_hi)
    nt_hi = torch.where(plain, nt_hi, t_hi + m_hi)
    c_lo, c_hi = cos_interval((t_lo + nt_lo) / 2, (t_hi + nt_hi) / 2)
    s_lo, s_hi = sin_interval((t_lo + nt_lo) / 2, (t_hi + nt_hi) / 2)
    d_lo, d_hi = 0.5 * h * (v_lo + nv_lo), 0.5 * h * (v_hi + nv_hi)  # distance flown, >= 0
    vs = limits.swarm_speed * h
    x = (
        x_lo + torch.minimum(d_lo * c_lo, d_hi * c_lo) - vs,
        x_hi + torch.maximum(d_lo * c_hi, d_hi * c_hi) - vs,
    )
    y = (
        y_lo + torch.minimum(d_lo * s_lo, d_hi * s_lo),
        y_hi + torch.maximum(d_lo * s_hi, d_hi * s_hi),
    )
    return (x, y, (nt_lo, nt_hi), (nv_lo, nv_hi))


def reach_horizon(subject: Subject, cell_lo, cell_hi, steps: int, split: int, scale):
    """(proven horizon per cell, dynamics-only horizon per cell, seconds); both <= ``steps``."""
    start = time.perf_counter()
    limits = subject.limits
    cells = cell_lo.shape[0]
    lo, hi, idx = cell_lo, cell_hi, torch.arange(cells)
    for _ in range(split):
        lo, hi = split_widest(lo, hi, scale)
        idx = torch.cat((idx, idx))
    horizon = torch.full((len(idx),), steps, dtype=torch.int64)
    v = (torch.full_like(lo[:, 0], limits.v_min), torch.full_like(lo[:, 0], limits.v_max))
    state = ((lo[:, 0], hi[:, 0]), (lo[:, 1], hi[:, 1]), (lo[:, 2], hi[:, 2]), v)
    alive = torch.arange(len(idx))
    h = limits.dt / limits.substeps
    for t in range(steps):
        box_lo = torch.stack([s[0] for s in state[:3]], -1)
        box_hi = torch.stack([s[1] for s in state[:3]], -1)
        h_lo, h_hi, s_lo, s_hi = subject.command_bounds(box_lo, box_hi)
        safe = (box_lo[:, 2] >= -LIMIT) & (box_hi[:, 2] <= LIMIT)
        for _ in range(limits.substeps):
            state = _substep(state, ((h_lo, h_hi), (s_lo, s_hi)), limits, h)
            safe &= (state[2][0] >= -LIMIT) & (state[2][1] <= LIMIT)
        horizon[alive[~safe]] = t
        alive = alive[safe]
        state = tuple((a[safe], b[safe]) for a, b in state)
        if not len(alive):
            break
    per_cell = torch.full((cells,), steps, dtype=torch.int64).scatter_reduce(
        0, idx, horizon, "amin"
    )
    turn_per_step = limits.a_lat_max * limits.dt / limits.v_min
    worst = torch.maximum(cell_lo[:, 2].abs(), cell_hi[:, 2].abs())
    dynamics = ((LIMIT - worst) / turn_per_step).floor().clamp(0, steps).long()
    return per_cell, dynamics, time.perf_counter() - start
