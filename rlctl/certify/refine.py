"""Decide every cell for one property: bound, search for a counterexample, bisect, repeat.

A cell is **proven** when every box of a partition of it has a margin bound <= 0, **refuted**
when a concrete point inside it has margin > 0 (the point is kept), **unknown** when the
budget ran out first, **n/a** when the property does not speak about it. Undecided boxes are
halved along their widest axis (in grid steps) up to ``refine.max_depth`` times; the boxes
still undecided at the end are attacked by projected sign-gradient ascent on the margin.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import torch

from rlctl.certify.boxes import sample_points, split_widest
from rlctl.certify.properties import NETWORK, Property
from rlctl.schema.certify import NOT_APPLICABLE, PROVEN, REFUTED, UNKNOWN, RefineSpec


@dataclass
class Verdicts:
    """Per cell: status, proven volume fraction, worst margin found and where."""

    status: torch.Tensor
    proven_volume: torch.Tensor
    worst_margin: torch.Tensor
    counterexample: torch.Tensor
    boxes: int
    seconds: float


def exact_commands(prop: Property):
    """``commands(points, path)`` on the float64 network."""
    subject = prop.subject

    def commands(points, path):
        heading, speed = subject.commands(points)
        return (heading, speed) if path == NETWORK else subject.safeguarded(heading, speed, points)

    return commands


class _Search:
    """The worst concrete margin per cell and the point that gave it."""

    def __init__(self, cells: int):
        self.margin = torch.full((cells,), -torch.inf, dtype=torch.float64)
        self.point = torch.full((cells, 3), torch.nan, dtype=torch.float64)

    def record(self, cell: torch.Tensor, margins: torch.Tensor, points: torch.Tensor):
        """``margins`` ``[B, S]`` at ``points`` ``[B, S, 3]`` of boxes in cells ``cell``."""
        if not len(cell):
            return
        best, where = margins.max(dim=1)
        pts = points[torch.arange(len(cell)), where]
        old = self.margin.clone()
        self.margin.scatter_reduce_(0, cell, best, "amax")
        hit = (best == self.margin[cell]) & (best > old[cell])
        self.point[cell[hit]] = pts[hit]  # every hit of a cell has its maximal margin


def _attack(prop, commands, lo, hi, centres, steps: int, gen) -> tuple[torch.Tensor, torch.Tensor]:
    """Sign-gradient ascent on the margin from a random start in each box: (margin, point)."""
    point = sample_points(lo, hi, 2, gen)[:, 1]
    best_m = torch.full((lo.shape[0],), -torch.inf, dtype=torch.float64)
    best_p = point.clone()
    for step in range(steps + 1):
        point = point.detach().requires_grad_(True)
        margin = prop.margin(commands, point[:, None], centres)[:, 0]
        better = margin.detach() > best_m
        best_m = torch.where(better, margin.detach(), best_m)
        best_p = torch.where(better[:, None], point.detach(), best_p)
        if step == steps:
            break
        (grad,) = torch.autograd.grad(margin.sum(), point, allow_unused=True)
        grad = torch.zeros_like(point) if grad is None else grad.nan_to_num(0.0)
        rate = 0.25 * (1 - step / steps) + 0.02
        point = torch.minimum(torch.maximum(point + rate * (hi - lo) * grad.sign(), lo), hi)
    return best_m, best_p


def decide(prop: Property, cell_lo, cell_hi, refine: RefineSpec, scale) -> Verdicts:
    """Every cell's verdict for ``prop`` (see the module docstring)."""
    start = time.perf_counter()
    gen = torch.Generator().manual_seed(refine.seed)
    cells = cell_lo.shape[0]
    centres = (cell_lo + cell_hi) / 2
    applicable = prop.applicable(cell_lo, cell_hi)
    proven_volume = torch.zeros(cells, dtype=torch.float64)
    search = _Search(cells)
    commands = exact_commands(prop)
    idx = applicable.nonzero().squeeze(-1)
    lo, hi, vol = cell_lo[idx], cell_hi[idx], torch.ones(len(idx), dtype=torch.float64)
    boxes = 0
    for depth in range(refine.max_depth + 1):
        if not len(idx):
            break
        boxes += len(idx)
        with torch.no_grad():
            proven = prop.upper(lo, hi, centres[idx]) <= 0
            proven_volume.index_add_(0, idx[proven], vol[proven])
            rest = ~proven
            points = sample_points(lo[rest], hi[rest], refine.samples, gen)
            margins = prop.margin(commands, points, centres[idx[rest]])
        search.record(idx[rest], margins, points)
        keep = rest & ~(search.margin[idx] > 0)
        lo, hi, idx, vol = lo[keep], hi[keep], idx[keep], vol[keep]
        if depth == refine.max_depth or 2 * len(idx) > refine.max_boxes:
            break
        lo, hi = split_widest(lo, hi, scale)
        idx, vol = torch.cat((idx, idx)), torch.cat((vol, vol)) / 2
    if refine.attack_steps and len(idx):
        margin, point = _attack(prop, commands, lo, hi, centres[idx], refine.attack_steps, gen)
        search.record(idx, margin[:, None], point[:, None])
    status = torch.full((cells,), UNKNOWN, dtype=torch.int8)
    status[proven_volume >= 1 - 1e-9] = PROVEN
    status[search.margin > 0] = REFUTED
    status[~applicable] = NOT_APPLICABLE
    return Verdicts(
        status, proven_volume, search.margin, search.point, boxes, time.perf_counter() - start
    )
