"""Wind: a constant wind per episode plus gusts, the air mass the drone flies in.

The drone's heading and airspeed are what its autopilot holds (``rlctl.sim.physics``); its
velocity over the ground is airspeed along the heading plus the wind, so the wind moves the
drone but never turns it. The swarm's path is a ground path (the swarm's own autopilots fly
it whatever the wind), so the set points move as in still air.

Gusts are the first-order (Dryden longitudinal) form of the Dryden turbulence model on each
horizontal axis, frozen turbulence traversed at the swarm speed: a Gauss-Markov process
with time constant tau = L / V_s, so over a control step dt the gust becomes
a g + sigma sqrt(1 - a^2) n, a = exp(-dt / tau), n standard normal per axis (exact for this
process, held over the step's sub-steps). The gust vector is truncated at
``GUST_TRUNCATION`` sigma in magnitude, so the wind has a bound (``wind_bound``)
that a guarantee can use: the stationary 2-D gust passes 4 sigma with probability
exp(-8) = 0.03 %.
"""

from __future__ import annotations

import math

import torch

from rlctl.sim.physics import FlightLimits
from rlctl.sim.random import name_code, normal_pair, step_keys, uniform_range
from rlctl.sim.randomize import level_scale

GUST_TRUNCATION = 4.0
"""Largest gust magnitude, in units of ``gust_sigma``."""
_GUST = name_code("gust")  # computed once: the compiled step cannot trace zlib


def wind_bound(limits: FlightLimits) -> float:
    """Largest wind speed the drone meets (m/s): the constant wind plus the truncated gust."""
    return limits.wind_speed + GUST_TRUNCATION * limits.gust_sigma


def has_wind(limits: FlightLimits) -> bool:
    """Whether the wind model is on (the still-air model is the default, bit for bit)."""
    return limits.wind_speed > 0 or limits.gust_sigma > 0


def gust_decay(limits: FlightLimits) -> float:
    """a = exp(-dt V_s / L): the gust's correlation from one control step to the next."""
    return math.exp(-limits.dt * limits.swarm_speed / limits.gust_length)


def _gust_sigma(state: dict, limits: FlightLimits):
    """The gust intensity of each episode: ``gust_sigma``, scaled where it is randomized
    (``rlctl.sim.randomize``), as ``[N, 1]`` or a number."""
    scale = level_scale(state, "gust_sigma")
    return limits.gust_sigma * (scale.unsqueeze(-1) if torch.is_tensor(scale) else scale)


def _truncate(gust: torch.Tensor, sigma) -> torch.Tensor:
    """Scale gusts ``[N, 2]`` longer than ``GUST_TRUNCATION`` sigma back to that length."""
    top = GUST_TRUNCATION * sigma
    length = torch.linalg.vector_norm(gust, dim=-1, keepdim=True)
    return gust * torch.clamp(top / length.clamp_min(1e-30), max=1.0)


def initial_wind(
    keys: torch.Tensor, limits: FlightLimits, levels: dict | None = None
) -> dict[str, torch.Tensor]:
    """The wind state of the episodes with ``keys`` ``[N]`` at their spawn (world frame).

    The constant wind blows from a direction drawn per episode (uniform, so uniform relative
    to the swarm too); the gust starts in its stationary distribution. ``wind_key`` keys the
    episode's gust stream: step t's draw is a pure function of (seed, episode, t).
    ``levels``: the episodes' randomized levels (``rlctl.sim.randomize``), if any.
    """
    levels = levels or {}
    direction = uniform_range(keys, "wind_direction", -math.pi, math.pi)
    speed = limits.wind_speed * level_scale(levels, "wind_speed")
    state = {"wind_x": speed * torch.cos(direction), "wind_y": speed * torch.sin(direction)}
    if limits.gust_sigma > 0:
        sigma = _gust_sigma(levels, limits)
        gust = _truncate(sigma * normal_pair(keys, "gust_start"), sigma)
        state.update(gust_x=gust[:, 0].contiguous(), gust_y=gust[:, 1].contiguous())
        state["wind_key"] = keys
    return state


def step_wind(state: dict, limits: FlightLimits) -> dict[str, torch.Tensor]:
    """The wind state after the control step ``state["step_count"]`` (gusts advance; the
    constant wind stays)."""
    out = {"wind_x": state["wind_x"], "wind_y": state["wind_y"]}
    if "gust_x" in state:
        a, sigma = gust_decay(limits), _gust_sigma(state, limits)
        n = normal_pair(step_keys(state["wind_key"], state["step_count"]), _GUST)
        kick = (sigma * math.sqrt(1.0 - a * a)) * n
        gust = torch.stack((state["gust_x"], state["gust_y"]), dim=-1) * a + kick
        gust = _truncate(gust, sigma)
        out.update(gust_x=gust[:, 0].contiguous(), gust_y=gust[:, 1].contiguous())
        out["wind_key"] = state["wind_key"]
    return out


def wind_now(state: dict) -> tuple[torch.Tensor, torch.Tensor] | None:
    """The wind blowing during the coming control step (world frame, m/s), None in still air."""
    if "wind_x" not in state:
        return None
    if "gust_x" not in state:
        return state["wind_x"], state["wind_y"]
    return state["wind_x"] + state["gust_x"], state["wind_y"] + state["gust_y"]


def ground_speed_error(psi, speed, wind, swarm_heading, lim: FlightLimits) -> torch.Tensor:
    """|drone velocity over the ground - the swarm's| (m/s), the join test's speed term:
    the airspeed along the heading ``psi`` (relative to the swarm), plus ``wind``, that of
    the step just flown (or None)."""
    if wind is None:
        return torch.hypot(speed * torch.cos(psi) - lim.swarm_speed, speed * torch.sin(psi))
    c, sn = torch.cos(swarm_heading), torch.sin(swarm_heading)
    along, across = c * wind[0] + sn * wind[1], c * wind[1] - sn * wind[0]
    ahead = speed * torch.cos(psi) + along - lim.swarm_speed
    return torch.hypot(ahead, speed * torch.sin(psi) + across)
