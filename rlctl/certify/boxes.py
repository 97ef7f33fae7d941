"""Boxes of situations (x, y, theta) and sound intervals of what the policy sees on them.

A box is ``lo, hi`` of shape ``[L, 3]``: drone minus set position (m, swarm frame) and the
drone heading relative to the swarm (rad), the axes of ``rlctl.schema.grid.GridSpec``.
``observation_bounds`` encloses ``rlctl.sim.observation.formation_observation`` over a box;
each of its five components is bounded exactly, their correlation is lost (bisection of the
box recovers it).
"""

from __future__ import annotations

import math

import torch

from rlctl.schema.grid import GridSpec
from rlctl.sim.observation import formation_observation, squash_distance

TWO_PI = 2 * math.pi
INPUT_SLACK = 1e-6
"""Widening of each observation bound: covers the float32 observation the controllers compute."""


def _contains(lo: torch.Tensor, hi: torch.Tensor, angle: float) -> torch.Tensor:
    """Whether ``angle + 2 pi n`` lies in [lo, hi] for some integer n."""
    return torch.floor((hi - angle) / TWO_PI) >= torch.ceil((lo - angle) / TWO_PI)


def cos_interval(lo: torch.Tensor, hi: torch.Tensor):
    """Exact (min, max) of cos over [lo, hi]."""
    ends = torch.stack((torch.cos(lo), torch.cos(hi)))
    low = torch.where(_contains(lo, hi, math.pi), -1.0, ends.amin(0))
    high = torch.where(_contains(lo, hi, 0.0), 1.0, ends.amax(0))
    return low, high


def sin_interval(lo: torch.Tensor, hi: torch.Tensor):
    """Exact (min, max) of sin over [lo, hi]: sin(a) = cos(a - pi/2)."""
    return cos_interval(lo - math.pi / 2, hi - math.pi / 2)


def distance_interval(lo: torch.Tensor, hi: torch.Tensor):
    """(min, max) distance from the set position over the box's (x, y) rectangle."""
    near = torch.stack((lo[:, :2], -hi[:, :2], torch.zeros_like(lo[:, :2]))).amax(0)
    far = torch.maximum(lo[:, :2].abs(), hi[:, :2].abs())
    return near.norm(dim=-1), far.norm(dim=-1)


def bearing_interval(lo: torch.Tensor, hi: torch.Tensor):
    """(min, max) of phi, the direction from drone to set position (atan2(-y, -x)).

    A rectangle clear of the origin subtends less than pi and its extreme directions are at
    corners; a rectangle touching the origin sees every direction.
    """
    corners = torch.stack(
        [torch.stack((xs, ys), -1) for xs in (lo[:, 0], hi[:, 0]) for ys in (lo[:, 1], hi[:, 1])]
    )
    centre = (lo[:, :2] + hi[:, :2]) / 2
    phi_c = torch.atan2(-centre[:, 1], -centre[:, 0])
    diff = torch.atan2(-corners[..., 1], -corners[..., 0]) - phi_c
    diff = diff - TWO_PI * torch.floor((diff + math.pi) / TWO_PI)
    touches = (lo[:, 0] <= 0) & (hi[:, 0] >= 0) & (lo[:, 1] <= 0) & (hi[:, 1] >= 0)
    low = torch.where(touches, phi_c - math.pi, phi_c + diff.amin(0))
    high = torch.where(touches, phi_c + math.pi, phi_c + diff.amax(0))
    return low, high


def observation_bounds(lo: torch.Tensor, hi: torch.Tensor, distance_scale: float):
    """(lower, upper) ``[L, 5]`` of the observation over each box (see module docstring)."""
    phi_lo, phi_hi = bearing_interval(lo, hi)
    psi_lo, psi_hi = phi_lo - hi[:, 2], phi_hi - lo[:, 2]
    ahead = cos_interval(psi_lo, psi_hi)
    left = sin_interval(psi_lo, psi_hi)
    d_lo, d_hi = distance_interval(lo, hi)
    inside_clamp = d_lo < 1.0  # the unit vector is -rel_pos / max(d, 1): shorter within 1 m
    ahead = tuple(torch.where(inside_clamp, s, a) for a, s in zip(ahead, (-1.0, 1.0), strict=False))
    left = tuple(torch.where(inside_clamp, s, a) for a, s in zip(left, (-1.0, 1.0), strict=False))
    dist = squash_distance(d_lo, distance_scale), squash_distance(d_hi, distance_scale)
    cos_h = cos_interval(lo[:, 2], hi[:, 2])
    sin_h = sin_interval(lo[:, 2], hi[:, 2])
    lower = torch.stack((ahead[0], left[0], dist[0], cos_h[0], -sin_h[1]), dim=-1)
    upper = torch.stack((ahead[1], left[1], dist[1], cos_h[1], -sin_h[0]), dim=-1)
    return lower - INPUT_SLACK, upper + INPUT_SLACK


def observe(points: torch.Tensor, distance_scale: float) -> torch.Tensor:
    """The exact observation of points ``[..., 3]`` (the function the bounds enclose)."""
    return formation_observation(points[..., :2], points[..., 2], distance_scale)


MIRROR = torch.tensor([1.0, -1.0, 1.0, 1.0, -1.0], dtype=torch.float64)
"""The observation of the mirrored situation (y, theta) -> (-y, -theta) is MIRROR * obs."""


def mirror_points(points: torch.Tensor) -> torch.Tensor:
    """(x, y, theta) -> (x, -y, -theta)."""
    return points * torch.tensor([1.0, -1.0, -1.0], dtype=points.dtype)


def grid_cells(spec: GridSpec) -> tuple[torch.Tensor, torch.Tensor]:
    """Every cell of the grid as a box (centre +- half a step), in ``GridSpec.cells`` order."""
    rel_pos, theta = spec.cells(torch.float64)
    centre = torch.cat((rel_pos, theta[..., None]), dim=-1).reshape(-1, 3)
    half = torch.tensor([spec.dx, spec.dy, math.radians(spec.dtheta)], dtype=torch.float64) / 2
    return centre - half, centre + half


def split_widest(lo: torch.Tensor, hi: torch.Tensor, scale: torch.Tensor):
    """Halve each box along its widest axis (widths measured in units of ``scale``)."""
    axis = ((hi - lo) / scale).argmax(-1)
    mid = (lo + hi).gather(1, axis[:, None]) / 2
    first_hi, second_lo = hi.clone(), lo.clone()
    first_hi.scatter_(1, axis[:, None], mid)
    second_lo.scatter_(1, axis[:, None], mid)
    return torch.cat((lo, second_lo)), torch.cat((first_hi, hi))


def sample_points(lo, hi, count: int, generator: torch.Generator) -> torch.Tensor:
    """``[L, count, 3]``: each box's centre first, then uniform random points inside it."""
    u = torch.rand(lo.shape[0], count, 3, generator=generator, dtype=torch.float64)
    u[:, 0] = 0.5
    return lo[:, None] + (hi - lo)[:, None] * u
