"""Domain randomization: each episode draws its own level of the disturbances listed in
``env.randomize``, up to the env's value of each.

A continuous disturbance (wind speed, gust intensity, position and heading noise) is
scaled per episode by u ~ U[0, 1); the actuation delay is drawn uniform in {0, ..., K}
(K = ``env.action_delay``). A trainer then meets every level from none to the stated one,
and every guarantee the validator derives for the stated value still holds, since each
needs less at a lower level. The draws come from the episode's key, so an episode flies
the same levels whatever batch it runs in. The levels stay in the env state
(``LEVEL_KEYS``) for the episode's length.
"""

from __future__ import annotations

import torch

from rlctl.sim.random import integers, uniform

RANDOMIZABLE = ("wind_speed", "gust_sigma", "position_noise", "heading_noise", "action_delay")
"""The env keys ``env.randomize`` may list."""
DELAY = "delay_steps"
"""State entry: the episode's actuation delay (control steps, int64)."""


def scale_key(name: str) -> str:
    """State entry of a continuous disturbance's per-episode scale in [0, 1)."""
    return f"scale_{name}"


LEVEL_KEYS = (*(scale_key(k) for k in RANDOMIZABLE if k != "action_delay"), DELAY)
"""Every state entry ``episode_levels`` may write (carried from step to step)."""


def episode_levels(keys: torch.Tensor, names, action_delay: int) -> dict[str, torch.Tensor]:
    """The levels ``[N]`` of the episodes with ``keys``, for the disturbances ``names``."""
    out = {}
    for name in names:
        if name == "action_delay":
            out[DELAY] = integers(keys, "level_action_delay", 0, action_delay)
        else:
            out[scale_key(name)] = uniform(keys, f"level_{name}")
    return out


def level_scale(state: dict, name: str):
    """The per-episode scale ``[N]`` of disturbance ``name`` in ``state``, or 1.0 (the
    env's value itself) where it is not randomized."""
    return state.get(scale_key(name), 1.0)


def delayed_command(state: dict, command: torch.Tensor):
    """(command flown, queues after the step) under an actuation delay: ``command``
    ``[2, N]`` (heading, speed) joins the queues ``[K, N]``; an episode whose own delay k
    (``DELAY``, if drawn) is below K reads its queue at depth k, not K."""
    heading, speed = state["queued_heading"], state["queued_speed"]
    queue = {
        "queued_heading": torch.cat((heading[1:], command[:1])),
        "queued_speed": torch.cat((speed[1:], command[1:])),
    }
    flown = torch.stack((heading[0], speed[0]))
    if DELAY in state:  # the newest command goes in at depth k; k = 0 flies it at once
        k = state[DELAY]
        depth = (k - 1).clamp(min=0).unsqueeze(0)
        for name, row in (("queued_heading", 0), ("queued_speed", 1)):
            queue[name] = queue[name].scatter(0, depth, command[row : row + 1])
        flown = torch.where(k > 0, flown, command)
    return flown, queue
