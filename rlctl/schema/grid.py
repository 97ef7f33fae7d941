"""The discretized observation space of the paper (III.B): a regular (x, y, theta) grid.

A cell is a situation of the drone relative to its set position, in the swarm frame:
``x, y`` = drone minus set position (m), ``theta`` = drone heading minus swarm heading.
Cell centres are multiples of the steps, as in the paper (``observation_ijk = (i dx, j dy,
k dtheta)``), so [0, 0] is the set position. Positions beyond the bounds clamp to the edge;
headings wrap, so the heading axis has exactly 360 / dtheta slices.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from rlctl.schema.checks import require
from rlctl.sim.physics import wrap_angle


@dataclass
class GridSpec:
    """YAML group ``grid``: bounds and steps of the discretized observation space."""

    x_max: float = 30000.0
    """Along-track half-width (m): cells cover [-x_max, x_max]."""
    y_max: float = 30000.0
    """Cross-track half-width (m)."""
    dx: float = 1500.0
    """Along-track step (m)."""
    dy: float = 1500.0
    """Cross-track step (m)."""
    dtheta: float = 5.0
    """Heading step (degrees); must divide 360."""

    def validate(self, prefix: str = "grid") -> None:
        """Finite positive steps no larger than the bounds; dtheta divides 360."""
        for key in ("x_max", "y_max", "dx", "dy", "dtheta"):
            value = getattr(self, key)
            ok = isinstance(value, int | float) and math.isfinite(value) and value > 0
            require(ok, f"{prefix}.{key}", value, "a number > 0")
        for step, bound in (("dx", "x_max"), ("dy", "y_max")):
            require(
                getattr(self, step) <= getattr(self, bound),
                f"{prefix}.{step}",
                getattr(self, step),
                f"(0, {prefix}.{bound}={getattr(self, bound)!r}]",
            )
        slices = 360.0 / self.dtheta
        require(
            abs(slices - round(slices)) <= 1e-6 and round(slices) >= 2,
            f"{prefix}.dtheta",
            self.dtheta,
            "a divisor of 360 no larger than 180 degrees (e.g. 5, 10, 15)",
        )

    @property
    def half_counts(self) -> tuple[int, int]:
        """Cells on each side of 0 along x and y."""
        return int(self.x_max // self.dx), int(self.y_max // self.dy)

    @property
    def shape(self) -> tuple[int, int, int]:
        """Cells along (x, y, theta); a grid file's actions are this shape plus ``(2,)``."""
        nx, ny = self.half_counts
        return 2 * nx + 1, 2 * ny + 1, round(360.0 / self.dtheta)

    def axes(self, dtype=torch.float32) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Cell centres: x (m), y (m), theta (rad, in [-pi, pi))."""
        nx, ny = self.half_counts
        n_theta = self.shape[2]
        x = torch.arange(-nx, nx + 1, dtype=dtype) * self.dx
        y = torch.arange(-ny, ny + 1, dtype=dtype) * self.dy
        k = torch.arange(n_theta) - n_theta // 2
        theta = k.to(dtype) * math.radians(self.dtheta)
        return x, y, theta

    def cells(self, dtype=torch.float32) -> tuple[torch.Tensor, torch.Tensor]:
        """Every cell as (rel_pos ``[Nx, Ny, Nt, 2]``, rel_heading ``[Nx, Ny, Nt]``)."""
        x, y, theta = self.axes(dtype)
        gx, gy, gt = torch.meshgrid(x, y, theta, indexing="ij")
        return torch.stack((gx, gy), dim=-1), gt

    def index(self, rel_pos: torch.Tensor, rel_heading: torch.Tensor):
        """Round to the nearest cell: (i, j, k) index tensors and an out-of-grid mask."""
        nx, ny = self.half_counts
        n_theta = self.shape[2]
        qi = torch.round(rel_pos[..., 0] / self.dx)
        qj = torch.round(rel_pos[..., 1] / self.dy)
        outside = (qi.abs() > nx) | (qj.abs() > ny)
        i = qi.clamp(-nx, nx).long() + nx
        j = qj.clamp(-ny, ny).long() + ny
        qk = torch.round(wrap_angle(rel_heading) / math.radians(self.dtheta)).long()
        k = torch.remainder(qk + n_theta // 2, n_theta)
        return i, j, k, outside

    def slice_index(self, theta_deg: float) -> int:
        """Index of the heading slice nearest to ``theta_deg``."""
        _, _, k, _ = self.index(torch.zeros(2), torch.tensor(math.radians(theta_deg)))
        return int(k)

    def mirror_theta_index(self) -> torch.Tensor:
        """k -> index of the slice with the opposite heading (left/right mirror)."""
        n_theta = self.shape[2]
        k = torch.arange(n_theta) - n_theta // 2
        return torch.remainder(-k + n_theta // 2, n_theta)
