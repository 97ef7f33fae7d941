"""The paper's observation of the drone's situation: five values in [-1, 1].

A pure function of the relative geometry, shared by the env transform and by every
learned-policy adapter, so a policy sees the same numbers in training and in evaluation.
"""

from __future__ import annotations

import torch


def squash_distance(distance: torch.Tensor, scale: float) -> torch.Tensor:
    """Increasing bijection [0, inf) -> [0, 1): d / (d + scale)."""
    return distance / (distance + scale)


def formation_observation(
    rel_pos: torch.Tensor, rel_heading: torch.Tensor, distance_scale: float
) -> torch.Tensor:
    """The 5 observation values, all in [-1, 1].

    (0, 1) unit vector from the drone to its set position, in the drone frame (x forward);
    (2) squashed distance; (3, 4) cos/sin of the swarm heading relative to the drone's.
    ``rel_pos`` is drone minus set position in the swarm frame, ``rel_heading`` the drone
    heading minus the swarm heading.
    """
    c, s = torch.cos(rel_heading), torch.sin(rel_heading)
    px, py = rel_pos[..., 0], rel_pos[..., 1]
    distance = torch.hypot(px, py)
    inv = -1.0 / distance.clamp_min(1.0)  # the vector to the set point is -rel_pos
    # rotate(-rel_pos, -rel_heading) / distance, written out
    ahead, left = (c * px + s * py) * inv, (c * py - s * px) * inv
    return torch.stack((ahead, left, squash_distance(distance, distance_scale), c, -s), dim=-1)


OBSERVATION_SIZE = 5
"""Length of ``formation_observation``'s last dimension: the networks' input size."""
