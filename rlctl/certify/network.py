"""A trained actor's mean network as plain float64 weights, the form bounds are computed on.

The deterministic action of the TanhNormal actor is ``tanh(loc)``, with ``loc`` the first
``act_dim`` outputs of its MLP (``NormalParamExtractor`` splits loc and scale). The
extraction is checked against the actor itself on random observations, so a change in
TorchRL's semantics stops the certificate instead of silently certifying another function.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict
from torch import nn
from torchrl.envs.utils import ExplorationType, set_exploration_type

ACTIVATIONS = {nn.ReLU: "relu", nn.Tanh: "tanh", nn.ELU: "elu"}


@dataclass
class Mlp:
    """Linear layers with one activation between them: ``W_k a + b_k``, then ``act``."""

    weights: list[torch.Tensor]
    biases: list[torch.Tensor]
    activation: str

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """The exact network (float64 when the weights are)."""
        for k, (w, b) in enumerate(zip(self.weights, self.biases, strict=False)):
            x = x @ w.T + b
            if k < len(self.weights) - 1:
                x = activate(self.activation, x)
        return x

    @property
    def out_features(self) -> int:
        return self.weights[-1].shape[0]


def activate(name: str, x: torch.Tensor) -> torch.Tensor:
    """The activation ``name`` (the ones ``rlctl.policies.networks.ACTIVATION`` offers)."""
    if name == "relu":
        return x.clamp_min(0)
    if name == "tanh":
        return torch.tanh(x)
    if name == "elu":
        return torch.nn.functional.elu(x)
    raise ValueError(f"activation {name!r}: allowed relu, tanh, elu")


def mean_network(actor, act_dim: int) -> Mlp:
    """The MLP inside a ``make_actor`` actor, as float64 weights; its first outputs are loc."""
    mlp = actor.module[0].module[0]
    weights, biases, names = [], [], set()
    for layer in mlp:
        if isinstance(layer, nn.Linear):
            weights.append(layer.weight.detach().double().clone())
            biases.append(layer.bias.detach().double().clone())
        elif type(layer) in ACTIVATIONS:
            if type(layer) is nn.ELU and layer.alpha != 1.0:
                raise ValueError(f"ELU(alpha={layer.alpha}): only alpha 1 is supported")
            names.add(ACTIVATIONS[type(layer)])
        else:
            raise ValueError(f"layer {layer!r} is not supported by the certifier")
    if len(names) > 1:
        raise ValueError(f"one activation per network is supported, got {sorted(names)}")
    net = Mlp(weights, biases, names.pop() if names else "relu")
    if net.out_features != 2 * act_dim:
        raise ValueError(f"expected {2 * act_dim} outputs (loc, scale), got {net.out_features}")
    return net


SQUASH_LIMIT = 1.0 - torch.finfo(torch.float32).resolution
"""TorchRL's TanhNormal clamps tanh to +-(1 - 1e-6) (``safetanh_noeps``); so do we."""


def squash(loc: torch.Tensor) -> torch.Tensor:
    """The actor's deterministic action from loc: tanh, clamped like TorchRL's (monotone)."""
    return torch.tanh(loc).clamp(-SQUASH_LIMIT, SQUASH_LIMIT)


MAX_LOC_ERROR = 1e-3
"""An extracted network farther than this from the float32 actor is refused."""
CHECK_SAMPLES = 4096


def check_against_actor(net: Mlp, actor, act_dim: int, samples: int = CHECK_SAMPLES):
    """(largest |loc - actor's loc|, largest |action - actor's action|) on random
    observations: float64 net against the float32 actor.

    A change in TorchRL's semantics (the action no longer ``squash(loc)``) stops the
    certificate; both errors are added to the bounds' slack (``load_subject``).
    """
    obs = torch.rand(samples, net.weights[0].shape[1], generator=torch.Generator().manual_seed(0))
    obs = 2 * obs - 1
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        out = actor(TensorDict({"observation": obs}, batch_size=[samples]))
    ours = net.forward(obs.double())[:, :act_dim]
    error = float((ours - out["loc"].double()).abs().max())
    action_error = float((squash(ours) - out["action"].double()).abs().max())
    if not (error <= MAX_LOC_ERROR and action_error <= error + 1e-5):  # squash: 1-Lipschitz
        raise ValueError(
            f"the extracted network differs from the actor (loc by {error:.2e}, action by "
            f"{action_error:.2e}): not a network the certifier can bound"
        )
    return error, action_error


def siamese(net: Mlp, mirror: torch.Tensor) -> Mlp:
    """One network computing ``[net(o), net(mirror * o)]``: bounds keep the two correlated."""
    weights, biases = [torch.cat((net.weights[0], net.weights[0] * mirror), dim=0)], []
    biases.append(torch.cat((net.biases[0], net.biases[0])))
    for w, b in zip(net.weights[1:], net.biases[1:], strict=False):
        weights.append(torch.block_diag(w, w))
        biases.append(torch.cat((b, b)))
    return Mlp(weights, biases, net.activation)
