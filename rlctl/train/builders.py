"""One builder per config group, in the spirit of TorchRL's sota-implementations/sac."""

from __future__ import annotations

from functools import partial

from torchrl.collectors import Collector, MultiSyncCollector
from torchrl.envs import RewardSum, TransformedEnv
from torchrl.modules import MLP, ValueOperator

from rlctl.envs.build import make_env
from rlctl.policies.networks import ACTIVATION
from rlctl.schema.train import TrainConfig


def make_train_env(cfg: TrainConfig, num_envs: int | None = None, seed: int | None = None):
    """The training env: the train scenario with the variant's action path.

    ``RewardSum`` adds ``episode_reward``, the running undiscounted return of each env, which
    the loop reads at episode ends.
    """
    env = make_env(
        cfg.env,
        cfg.scenario[cfg.train_scenario],
        num_envs=num_envs or cfg.collector.num_envs,
        seed=cfg.seed if seed is None else seed,
        reward=cfg.reward,
        safeguards=cfg.safeguards if cfg.variant.safeguards else None,
        control=cfg.control,
        heading_only=cfg.variant.heading_only,
    )
    env.append_transform(RewardSum())
    return env


def make_qvalue(cfg: TrainConfig, env: TransformedEnv) -> ValueOperator:
    """Q(observation, action), the actor's hidden sizes."""
    obs_dim = env.observation_spec["observation"].shape[-1]
    act_dim = env.action_spec.shape[-1]
    net = MLP(
        in_features=obs_dim + act_dim,
        out_features=1,
        num_cells=list(cfg.model.hidden),
        activation_class=ACTIVATION[cfg.model.activation],
    )
    return ValueOperator(net, in_keys=["observation", "action"])


def make_collector(cfg: TrainConfig, env, actor, total_frames: int, init_random_frames: int):
    """One in-process ``Collector`` over the batched env, or ``collector.workers`` processes.

    With workers, each process steps its own batched env of ``num_envs / workers`` drones
    (seeds ``seed + k``); batches come back stacked ``[workers, envs, time]``.
    """
    workers = cfg.collector.workers
    if workers > 1:
        per = cfg.collector.num_envs // workers
        return MultiSyncCollector(
            [partial(make_train_env, cfg, per, cfg.seed + k) for k in range(workers)],
            actor,
            frames_per_batch=cfg.collector.frames_per_batch,
            total_frames=total_frames,
            init_random_frames=init_random_frames,
        )
    return Collector(
        env,
        actor,
        frames_per_batch=cfg.collector.frames_per_batch,
        total_frames=total_frames,
        init_random_frames=init_random_frames,
    )
