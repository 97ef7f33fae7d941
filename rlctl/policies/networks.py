"""The actor network, built from the config alone so a policy file can be rebuilt anywhere."""

from __future__ import annotations

from tensordict.nn import InteractionType, NormalParamExtractor
from torch import nn
from torchrl.data import Bounded
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal

from rlctl.controllers.keyed import KeyedModule
from rlctl.schema.train import TrainConfig
from rlctl.sim.observation import OBSERVATION_SIZE

ACTIVATION = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU}


def action_size(cfg: TrainConfig) -> int:
    """1 (heading) for the heading-only variant, else 2 (heading, speed)."""
    return 1 if cfg.variant.heading_only else 2


def make_actor(cfg: TrainConfig) -> ProbabilisticActor:
    """Gaussian policy squashed by tanh into the [-1, 1] action box."""
    act_dim = action_size(cfg)
    net = nn.Sequential(
        MLP(
            in_features=OBSERVATION_SIZE,
            out_features=2 * act_dim,
            num_cells=list(cfg.model.hidden),
            activation_class=ACTIVATION[cfg.model.activation],
        ),
        NormalParamExtractor(scale_mapping="biased_softplus_1.0"),
    )
    module = KeyedModule(net, in_keys=["observation"], out_keys=["loc", "scale"])
    return ProbabilisticActor(
        module,
        in_keys=["loc", "scale"],
        spec=Bounded(low=-1.0, high=1.0, shape=(act_dim,)),
        distribution_class=TanhNormal,
        distribution_kwargs={"low": -1.0, "high": 1.0},
        default_interaction_type=InteractionType.RANDOM,
        return_log_prob=cfg.algo.name == "ppo",  # PPO's ratio needs the behaviour log-prob
    )
