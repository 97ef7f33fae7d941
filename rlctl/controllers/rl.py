"""The ``rl`` controller: a trained actor behind the same keys as the baselines.

It recomputes the observation from the physical keys with the *training* config's
distance scale, and re-applies the training variant's action path (heading-only padding,
safeguards), so a policy evaluates exactly as it was trained, whatever env it is plugged in.
"""

from __future__ import annotations

import torch
from omegaconf import OmegaConf
from tensordict.nn import TensorDictModule, TensorDictModuleBase, TensorDictSequential
from torch import nn
from torchrl.envs.utils import ExplorationType, set_exploration_type

from rlctl.controllers.registry import safeguard_module
from rlctl.envs.transforms import formation_observation
from rlctl.sim.physics import FlightLimits


class Observation(nn.Module):
    def __init__(self, distance_scale: float):
        super().__init__()
        self.distance_scale = distance_scale

    def forward(self, rel_pos, rel_heading):
        return formation_observation(rel_pos, rel_heading, self.distance_scale)


class PadSpeed(nn.Module):
    """Heading-only action -> (heading, mid-range speed); the speed safeguard sets it."""

    def forward(self, action):
        return torch.cat((action, torch.zeros_like(action)), dim=-1)


class Deterministic(TensorDictModuleBase):
    """Run a stochastic actor at its mode (evaluation, analysis)."""

    def __init__(self, actor):
        super().__init__()
        self.actor = actor
        self.in_keys, self.out_keys = actor.in_keys, actor.out_keys

    def forward(self, tensordict):
        with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
            return self.actor(tensordict)


def rl_controller(
    actor, train_cfg, limits: FlightLimits, safeguards: bool | None = None
) -> TensorDictSequential:
    """Wrap a trained actor as a controller; ``train_cfg`` is the TrainConfig that trained it.

    ``safeguards`` None follows the training variant; True forces them on (``rl+safeguards``);
    False gives the network's own action (what the discretized grid stores).
    """
    modules = [
        TensorDictModule(
            Observation(train_cfg.env.distance_scale),
            in_keys=["rel_pos", "rel_heading"],
            out_keys=["observation"],
        ),
        Deterministic(actor),
    ]
    if train_cfg.variant.heading_only:
        modules.append(TensorDictModule(PadSpeed(), in_keys=["action"], out_keys=["action"]))
    if train_cfg.variant.safeguards if safeguards is None else safeguards:
        modules.append(safeguard_module(limits, train_cfg.control, train_cfg.safeguards))
    return TensorDictSequential(*modules)


def load_rl_controller(path, limits: FlightLimits | None, safeguards: bool | None = None):
    """(controller, TrainConfig) from a policy file or run directory.

    ``limits`` None uses the physics the policy was trained with.
    """
    from rlctl.train.builders import make_actor, make_train_env
    from rlctl.train.checkpoint import load_policy_file
    from rlctl.train.schema import TrainConfig

    payload = load_policy_file(path)
    train_cfg = OmegaConf.to_object(
        OmegaConf.merge(OmegaConf.structured(TrainConfig), OmegaConf.create(payload["config"]))
    )
    actor = make_actor(train_cfg, make_train_env(train_cfg, num_envs=1))
    try:
        actor.load_state_dict(payload["actor"])
    except RuntimeError as err:
        raise ValueError(f"{path}: the actor does not match its own config ({err})") from err
    limits = train_cfg.env.limits() if limits is None else limits
    return rl_controller(actor, train_cfg, limits, safeguards), train_cfg
