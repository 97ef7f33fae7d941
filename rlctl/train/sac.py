"""SAC (TorchRL ``SACLoss`` + ``SoftUpdate``) over a replay buffer, fixed update-to-data ratio."""

from __future__ import annotations

import torch
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.objectives import SACLoss, SoftUpdate

from rlctl.policies.files import (
    BUFFER_FORMAT,
    ArtifactError,
    read_payload,
    tree_to,
    write_payload,
)
from rlctl.schema.train import TrainConfig
from rlctl.train.builders import make_qvalue

SAC_METRICS = ["loss_actor", "loss_qvalue", "loss_alpha", "alpha", "entropy"]
STORED_KEYS = [
    "observation",
    "action",
    ("next", "observation"),
    ("next", "reward"),
    ("next", "done"),
    ("next", "terminated"),
]
"""What the replay buffer keeps of each transition: all ``SACLoss`` reads."""


def make_sac_loss(cfg: TrainConfig, actor, qvalue, env) -> tuple[SACLoss, SoftUpdate]:
    """``SACLoss`` with two delayed Q-networks, and its Polyak ``SoftUpdate``."""
    loss = SACLoss(
        actor_network=actor,
        qvalue_network=qvalue,
        num_qvalue_nets=2,
        alpha_init=cfg.algo.alpha_init,
        target_entropy="auto" if cfg.algo.target_entropy is None else cfg.algo.target_entropy,
        delay_qvalue=True,
        action_spec=env.action_spec[0],
    )
    loss.make_value_estimator(gamma=cfg.algo.gamma)
    return loss, SoftUpdate(loss, tau=cfg.algo.tau)


def make_sac_optimizers(cfg: TrainConfig, loss: SACLoss) -> dict[str, torch.optim.Optimizer]:
    """One Adam each for the actor, the critics and the temperature."""

    def adam(params):
        return torch.optim.Adam(params, lr=cfg.optim.lr, weight_decay=cfg.optim.weight_decay)

    return {
        "actor": adam(loss.actor_network_params.flatten_keys().values()),
        "critic": adam(loss.qvalue_network_params.flatten_keys().values()),
        "alpha": torch.optim.Adam([loss.log_alpha], lr=cfg.optim.lr),
    }


class SacAlgorithm:
    """Store each batch; once past the random frames, ``utd_ratio`` x its size updates."""

    metric_keys = SAC_METRICS

    def __init__(self, cfg: TrainConfig, env, actor):
        self.cfg, self.device = cfg, env.device
        qvalue = make_qvalue(cfg, env).to(env.device)
        self.loss, self.target = make_sac_loss(cfg, actor, qvalue, env)
        self.loss.to(env.device)
        self.optims = make_sac_optimizers(cfg, self.loss)
        storage = LazyTensorStorage(cfg.replay_buffer.size, device=env.device)
        self.buffer = TensorDictReplayBuffer(storage=storage, batch_size=cfg.algo.batch_size)
        self.init_random_frames = cfg.collector.init_random_frames
        self._update = torch.compile(self.update_step) if cfg.algo.compile else self.update_step

    def store(self, data) -> None:
        """Add a batch's transitions to the replay buffer (``STORED_KEYS`` only)."""
        self.buffer.extend(data.reshape(-1).select(*STORED_KEYS))

    def update_step(self, batch) -> dict[str, torch.Tensor]:
        """One gradient step of actor, critics and temperature on ``batch``, then Polyak."""
        out = self.loss(batch)
        total = out["loss_actor"] + out["loss_qvalue"] + out["loss_alpha"]
        for opt in self.optims.values():
            opt.zero_grad()
        total.backward()
        for opt in self.optims.values():
            opt.step()
        self.target.step()
        return {k: out[k] for k in SAC_METRICS}

    def update(self, data, frames: int) -> tuple[int, dict[str, float]]:
        """Store ``data``; past ``init_random_frames``, ``utd_ratio`` x its size updates.

        Returns (updates, mean metrics); (0, {}) while ``frames`` is within the random frames.
        """
        self.store(data)
        if frames < self.init_random_frames:
            return 0, {}
        n_updates = max(1, round(self.cfg.algo.utd_ratio * data.numel()))
        # summed in float64 where the losses are (the same sums as Python floats), read
        # once: on a GPU an .item() per update would wait for every kernel to finish
        sums = torch.zeros(len(SAC_METRICS), dtype=torch.float64, device=self.device)
        for _ in range(n_updates):
            out = self._update(self.buffer.sample())
            sums += torch.stack([out[k].detach().double() for k in SAC_METRICS])
        means = [v / n_updates for v in sums.tolist()]
        return n_updates, dict(zip(SAC_METRICS, means, strict=True))

    def state_dict(self) -> dict:
        return {
            "loss": self.loss.state_dict(),
            "optim": {k: o.state_dict() for k, o in self.optims.items()},
        }

    def load_state_dict(self, state: dict) -> None:
        self.loss.load_state_dict(state["loss"])
        for name, opt in self.optims.items():
            opt.load_state_dict(state["optim"][name])

    def dump_buffer(self, path) -> None:
        """The buffer's plain tensors and counters into directory ``path``.

        Not TorchRL's ``dumps``: its ``loads`` unpickles a file, which could run code.
        """
        state = tree_to(self.buffer.state_dict(), torch.device("cpu"))  # loads anywhere
        write_payload(path / "buffer.pt", {"format": BUFFER_FORMAT, **state})

    def load_buffer(self, path) -> None:
        """Restore what ``dump_buffer`` wrote, read as plain data."""
        if not (path / "buffer.pt").exists() and path.is_dir():
            raise ArtifactError(
                f"{path}: a replay buffer in TorchRL's pickled format (written before rlctl "
                "stored it as plain tensors): refused, rlctl never unpickles a file"
            )
        state = read_payload(path / "buffer.pt", BUFFER_FORMAT)
        state.pop("format")
        # read onto the CPU; an empty storage adopts the tensors it is given as they are
        self.buffer.load_state_dict(tree_to(state, self.device))
