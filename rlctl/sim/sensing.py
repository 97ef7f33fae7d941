"""Sensing: what a controller sees of its relative geometry, noisy and possibly stale.

A fix of the drone's position relative to its set point (swarm frame, m) and of its heading
relative to the swarm (rad) is taken every ``fix_interval`` control steps, each with
independent Gaussian errors (``position_noise`` m per axis, ``heading_noise`` rad), and held
until the next: between fixes a controller sees the last one, stale. The errors are drawn
from the counter-based stream of (seed, episode, step), so an episode senses the same
whatever batch it runs in. The physics, the join test, the reward and every metric use the
true state; only what a controller reads (``rel_pos``, ``rel_heading``) is sensed.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from rlctl.sim.physics import wrap_angle
from rlctl.sim.random import name_code, normal_pair, step_keys
from rlctl.sim.randomize import level_scale

_POSITION, _HEADING = name_code("fix_position"), name_code("fix_heading")  # compiled: no zlib
FIX_KEYS = ("fix_x", "fix_y", "fix_heading")
"""Env state of the last fix: relative position (swarm frame, m) and relative heading."""


@dataclass(frozen=True)
class Sensing:
    """The sensor model of one env (``env.position_noise``, ``heading_noise``, ``fix_interval``)."""

    position_noise: float = 0.0
    """Standard deviation of a fix's relative position, per axis (m)."""
    heading_noise: float = 0.0
    """Standard deviation of a fix's relative heading (rad)."""
    fix_interval: int = 1
    """Control steps from one fix to the next (1: a fresh fix every step)."""

    @property
    def perfect(self) -> bool:
        """Exact and fresh at every step: the paper's sensing, and no sensing state."""
        return self.position_noise == 0 and self.heading_noise == 0 and self.fix_interval == 1


def take_fix(
    key: torch.Tensor,
    step: torch.Tensor,
    rel_x: torch.Tensor,
    rel_y: torch.Tensor,
    rel_heading: torch.Tensor,
    sensing: Sensing,
    levels: dict | None = None,
) -> dict[str, torch.Tensor]:
    """A fix of the true relative geometry ``[N]`` at ``step`` ``[N]`` of the episodes keyed
    ``key`` ``[N]``: the truth plus this step's errors, scaled per episode where ``levels``
    (the state, ``rlctl.sim.randomize``) randomizes them."""
    levels = levels or {}
    keys = step_keys(key, step)
    sigma = sensing.position_noise * level_scale(levels, "position_noise")
    sigma = sigma.unsqueeze(-1) if torch.is_tensor(sigma) else sigma
    position = sigma * normal_pair(keys, _POSITION)
    heading_sigma = sensing.heading_noise * level_scale(levels, "heading_noise")
    heading = heading_sigma * normal_pair(keys, _HEADING)[:, 0]
    return {
        "fix_x": rel_x + position[:, 0],
        "fix_y": rel_y + position[:, 1],
        "fix_heading": wrap_angle(rel_heading + heading),
    }


def next_fix(
    held: dict, step: torch.Tensor, rel_x, rel_y, rel_heading, sensing: Sensing
) -> dict[str, torch.Tensor]:
    """The fix after the control step that ends at ``step`` ``[N]``: a new one where ``step``
    is a multiple of the fix interval, else the one ``held`` (the state before the step)."""
    fresh = take_fix(held["sense_key"], step, rel_x, rel_y, rel_heading, sensing, held)
    if sensing.fix_interval == 1:
        return fresh
    due = step % sensing.fix_interval == 0
    return {k: torch.where(due, fresh[k], held[k]) for k in FIX_KEYS}


def show_fix(s: dict, out: dict) -> None:
    """Show controllers the fix of state ``s``, the truth kept as ``true_rel_*``."""
    out["true_rel_pos"], out["true_rel_heading"] = out["rel_pos"], out["rel_heading"]
    out["rel_pos"] = torch.stack((s["fix_x"], s["fix_y"])).T  # [N, 2] view of contiguous rows
    out["rel_heading"] = s["fix_heading"]
