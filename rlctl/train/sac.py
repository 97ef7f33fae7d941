"""SAC (torchrl ``SACLoss`` + ``SoftUpdate``) over a replay buffer, fixed update-to-data ratio."""

from __future__ import annotations

from rlctl.train.builders import (
    STORED_KEYS,
    make_qvalue,
    make_replay_buffer,
    make_sac_loss,
    make_sac_optimizers,
)
from rlctl.train.schema import TrainConfig

SAC_METRICS = ["loss_actor", "loss_qvalue", "loss_alpha", "alpha", "entropy"]


class SacAlgorithm:
    metric_keys = SAC_METRICS
    buffer_keys = STORED_KEYS

    def __init__(self, cfg: TrainConfig, env, actor):
        self.cfg = cfg
        self.loss, self.target = make_sac_loss(cfg, actor, make_qvalue(cfg, env), env)
        self.optims = make_sac_optimizers(cfg, self.loss)
        self.buffer = make_replay_buffer(cfg)
        self.init_random_frames = cfg.collector.init_random_frames

    def update(self, data, frames: int) -> tuple[int, dict[str, float]]:
        """Store the batch; once past the random frames, ``utd_ratio`` x its size updates."""
        self.buffer.extend(data.reshape(-1).select(*STORED_KEYS))
        if frames < self.init_random_frames:
            return 0, {}
        n_updates = max(1, round(self.cfg.algo.utd_ratio * data.numel()))
        sums = dict.fromkeys(SAC_METRICS, 0.0)
        for _ in range(n_updates):
            out = self.loss(self.buffer.sample())
            total = out["loss_actor"] + out["loss_qvalue"] + out["loss_alpha"]
            for opt in self.optims.values():
                opt.zero_grad()
            total.backward()
            for opt in self.optims.values():
                opt.step()
            self.target.step()
            for k in SAC_METRICS:
                sums[k] += out[k].item()
        return n_updates, {k: v / n_updates for k, v in sums.items()}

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
        self.buffer.dumps(path)

    def load_buffer(self, path) -> None:
        self.buffer.loads(path)
