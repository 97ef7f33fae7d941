"""DISCRETE RL at run time: the action of the nearest grid cell (paper III.B.d).

The grid holds the policy's own output for every cell; an observation is rounded to its
cell by the steps (round half to even, as ``torch.round`` and Python's ``round``), positions
beyond the bounds clamp to the edge and headings wrap. ``GridLookup`` is the batched torch
form, ``GridTable`` the same rule in plain Python for one decision at a time.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from rlctl.schema.grid import GridSpec

GRID_KEYS = ["rel_pos", "rel_heading"]
"""The env keys the lookup reads."""


class GridLookup(nn.Module):
    """Batched lookup: nearest cell's action; positions off the grid clamp to its edge."""

    def __init__(self, actions: torch.Tensor, spec: GridSpec):
        super().__init__()
        self.spec = spec
        self.register_buffer("actions", actions)

    def forward(self, rel_pos, rel_heading):
        """(nearest cell's action ``[..., 2]``, off-grid mask); ``rel_pos`` in m, heading in rad."""
        i, j, k, outside = self.spec.index(rel_pos, rel_heading)
        return self.actions[i, j, k], outside


class TrustMap(nn.Module):
    """Cells where ``rlctl certify`` proved every property it was asked for (a bool grid)."""

    def __init__(self, trusted: torch.Tensor, spec: GridSpec, properties: list[str]):
        super().__init__()
        self.spec, self.properties = spec, properties
        self.register_buffer("trusted", trusted)

    def forward(self, rel_pos, rel_heading):
        """Whether each situation lies in a trusted cell (off the map: not trusted)."""
        i, j, k, outside = self.spec.index(rel_pos, rel_heading)
        return self.trusted[i, j, k] & ~outside


class GridTable:
    """The same lookup in plain Python, for one decision at a time (no tensor overhead).

    ``table(x, y, theta)`` -> the stored action tuple; a closure over local constants, so a
    decision is a handful of float operations and one list index.
    """

    def __init__(self, actions: torch.Tensor, spec: GridSpec):
        self.lookup = _make_lookup(actions, spec)

    def __call__(self, x: float, y: float, theta: float) -> tuple[float, ...]:
        return self.lookup(x, y, theta)


def _make_lookup(actions: torch.Tensor, spec: GridSpec):
    nx, ny = spec.half_counts
    n = spec.shape[2]
    half = n // 2
    inv_dx, inv_dy = 1.0 / spec.dx, 1.0 / spec.dy
    inv_t = 1.0 / math.radians(spec.dtheta)
    stride_i = (2 * ny + 1) * n
    table = [tuple(a) for a in actions.reshape(-1, actions.shape[-1]).tolist()]

    def lookup(x: float, y: float, theta: float, _round=round) -> tuple[float, ...]:
        i = _round(x * inv_dx)
        i = nx if i > nx else (-nx if i < -nx else i)
        j = _round(y * inv_dy)
        j = ny if j > ny else (-ny if j < -ny else j)
        return table[(i + nx) * stride_i + (j + ny) * n + (_round(theta * inv_t) + half) % n]

    return lookup
