"""PPO (torchrl ``ClipPPOLoss`` + ``GAE``), on-policy, as the paper also compared.

Per collected batch: advantages by GAE over each env's trajectory, then ``ppo_epochs``
passes over the batch in shuffled minibatches of ``batch_size`` (a ``TensorDictReplayBuffer``
with ``SamplerWithoutReplacement``, as in TorchRL's sota-implementations/ppo).
"""

from __future__ import annotations

import torch
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers import SamplerWithoutReplacement
from torchrl.modules import MLP, ValueOperator
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

from rlctl.policies.networks import ACTIVATION
from rlctl.schema.train import TrainConfig

PPO_METRICS = ["loss_objective", "loss_critic", "loss_entropy", "entropy"]
MAX_GRAD_NORM = 1.0


def make_critic(cfg: TrainConfig, env) -> ValueOperator:
    """The state-value network, the actor's hidden sizes."""
    net = MLP(
        in_features=env.observation_spec["observation"].shape[-1],
        out_features=1,
        num_cells=list(cfg.model.hidden),
        activation_class=ACTIVATION[cfg.model.activation],
    )
    return ValueOperator(net, in_keys=["observation"])


class PpoAlgorithm:
    """GAE over each batch, then ``ppo_epochs`` passes of shuffled minibatches."""

    metric_keys = PPO_METRICS
    init_random_frames = 0
    """On-policy: the policy acts from the first frame."""

    def __init__(self, cfg: TrainConfig, env, actor):
        self.cfg, self.device = cfg, env.device
        critic = make_critic(cfg, env).to(env.device)
        with torch.no_grad():
            critic(env.reset())
        self.advantage = GAE(gamma=cfg.algo.gamma, lmbda=cfg.algo.gae_lambda, value_network=critic)
        self.loss = ClipPPOLoss(
            actor_network=actor,
            critic_network=critic,
            clip_epsilon=cfg.algo.clip_epsilon,
            entropy_coeff=cfg.algo.entropy_coef,
            normalize_advantage=True,
        ).to(env.device)
        self.optim = torch.optim.Adam(
            self.loss.parameters(), lr=cfg.optim.lr, weight_decay=cfg.optim.weight_decay
        )
        self.minibatches = TensorDictReplayBuffer(
            storage=LazyTensorStorage(cfg.collector.frames_per_batch, device=env.device),
            sampler=SamplerWithoutReplacement(),
            batch_size=cfg.algo.batch_size,
        )

    def update(self, data, frames: int) -> tuple[int, dict[str, float]]:
        """GAE on ``data``, then the epochs of minibatch steps; (updates, mean metrics).

        ``frames`` does not matter: on-policy, every batch is learnt from.
        """
        with torch.no_grad():
            self.advantage(data)
        self.minibatches.empty()
        self.minibatches.extend(data.reshape(-1))
        per_epoch = max(1, data.numel() // self.cfg.algo.batch_size)
        # float64 sums read once (as SacAlgorithm.update): no host sync per minibatch
        sums = torch.zeros(len(PPO_METRICS), dtype=torch.float64, device=self.device)
        n_updates = 0
        for _ in range(self.cfg.algo.ppo_epochs):
            for _ in range(per_epoch):
                out = self.loss(self.minibatches.sample())
                total = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
                self.optim.zero_grad()
                total.backward()
                torch.nn.utils.clip_grad_norm_(self.loss.parameters(), MAX_GRAD_NORM)
                self.optim.step()
                sums += torch.stack([out[k].detach().double() for k in PPO_METRICS])
                n_updates += 1
        means = [v / n_updates for v in sums.tolist()]
        return n_updates, dict(zip(PPO_METRICS, means, strict=True))

    def state_dict(self) -> dict:
        return {"loss": self.loss.state_dict(), "optim": {"ppo": self.optim.state_dict()}}

    def load_state_dict(self, state: dict) -> None:
        self.loss.load_state_dict(state["loss"])
        self.optim.load_state_dict(state["optim"]["ppo"])

    def dump_buffer(self, path) -> None:
        """On-policy: nothing outlives a batch."""

    def load_buffer(self, path) -> None:
        """On-policy: nothing to restore."""
