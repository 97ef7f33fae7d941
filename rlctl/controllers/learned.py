"""Adapters that put a trained network behind the controllers' keys.

The *action path* of a learned policy is what happens between the network's output and the
command flown: the heading-only padding (the speed then comes from the speed safeguard) and
the safeguards. The env transforms and the controllers both build it from these pieces.
"""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModuleBase, TensorDictSequential
from torch import nn
from torchrl.envs.utils import ExplorationType, set_exploration_type

from rlctl.controllers.keyed import KeyedModule
from rlctl.controllers.safeguards import safeguard_module
from rlctl.schema.control import ControlSpec, SafeguardSpec
from rlctl.sim.observation import formation_observation
from rlctl.sim.physics import FlightLimits


def pad_heading_only(action: torch.Tensor) -> torch.Tensor:
    """Heading-only action -> (heading, mid-range speed); the speed safeguard sets the speed."""
    return torch.cat((action, torch.zeros_like(action)), dim=-1)


class Observation(nn.Module):
    """The policy's observation from the physical keys, with its training distance scale."""

    def __init__(self, distance_scale: float):
        super().__init__()
        self.distance_scale = distance_scale

    def forward(self, rel_pos, rel_heading):
        return formation_observation(rel_pos, rel_heading, self.distance_scale)


class PadSpeed(nn.Module):
    """``pad_heading_only`` as a module."""

    def forward(self, action):
        return pad_heading_only(action)


class Deterministic(TensorDictModuleBase):
    """Run a stochastic actor at its mode (evaluation, analysis)."""

    def __init__(self, actor):
        super().__init__()
        self.actor = actor
        self.in_keys, self.out_keys = actor.in_keys, actor.out_keys

    def forward(self, tensordict):
        with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
            return self.actor(tensordict)


def action_path(
    source,
    *,
    heading_only: bool,
    safeguards: bool,
    limits: FlightLimits,
    control: ControlSpec,
    spec: SafeguardSpec,
) -> TensorDictSequential:
    """``source`` (a TensorDict module writing ``action``) then padding, then safeguards."""
    modules = [source]
    if heading_only:
        modules.append(KeyedModule(PadSpeed(), in_keys=["action"], out_keys=["action"]))
    if safeguards:
        modules.append(safeguard_module(limits, control, spec))
    return TensorDictSequential(*modules)


def network_controller(actor, distance_scale: float, **path) -> TensorDictSequential:
    """A trained actor as a controller: observation, deterministic actor, action path."""
    observe = KeyedModule(
        Observation(distance_scale), in_keys=["rel_pos", "rel_heading"], out_keys=["observation"]
    )
    return action_path(TensorDictSequential(observe, Deterministic(actor)), **path)
