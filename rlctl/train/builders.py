"""One builder per config group, in the spirit of TorchRL's sota-implementations/sac."""

from __future__ import annotations

from functools import partial

import torch
from tensordict.nn import InteractionType, NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.collectors import Collector, MultiSyncCollector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import TransformedEnv
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import SACLoss, SoftUpdate

from rlctl.envs.build import make_env
from rlctl.train.schema import TrainConfig

ACTIVATION = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU}
STORED_KEYS = [
    "observation",
    "action",
    ("next", "observation"),
    ("next", "reward"),
    ("next", "done"),
    ("next", "terminated"),
]


def make_train_env(cfg: TrainConfig, num_envs: int | None = None, seed: int | None = None):
    """The training env: the train scenario with the variant's action path."""
    return make_env(
        cfg.env,
        cfg.scenario[cfg.train_scenario],
        num_envs=num_envs or cfg.collector.num_envs,
        seed=cfg.seed if seed is None else seed,
        reward=cfg.reward,
        safeguards=cfg.safeguards if cfg.variant.safeguards else None,
        control=cfg.control,
        heading_only=cfg.variant.heading_only,
    )


def make_actor(cfg: TrainConfig, env: TransformedEnv) -> ProbabilisticActor:
    """Gaussian policy squashed by tanh into the [-1, 1] action box, sizes from the specs."""
    obs_dim = env.observation_spec["observation"].shape[-1]
    action_spec = env.action_spec
    act_dim = action_spec.shape[-1]
    net = nn.Sequential(
        MLP(
            in_features=obs_dim,
            out_features=2 * act_dim,
            num_cells=list(cfg.model.hidden),
            activation_class=ACTIVATION[cfg.model.activation],
        ),
        NormalParamExtractor(scale_mapping="biased_softplus_1.0"),
    )
    module = TensorDictModule(net, in_keys=["observation"], out_keys=["loc", "scale"])
    return ProbabilisticActor(
        module,
        in_keys=["loc", "scale"],
        spec=action_spec[0] if action_spec.ndim > 1 else action_spec,
        distribution_class=TanhNormal,
        distribution_kwargs={"low": -1.0, "high": 1.0},
        default_interaction_type=InteractionType.RANDOM,
        return_log_prob=cfg.algo.name == "ppo",  # PPO's ratio needs the behaviour log-prob
    )


def make_qvalue(cfg: TrainConfig, env: TransformedEnv) -> ValueOperator:
    obs_dim = env.observation_spec["observation"].shape[-1]
    act_dim = env.action_spec.shape[-1]
    net = MLP(
        in_features=obs_dim + act_dim,
        out_features=1,
        num_cells=list(cfg.model.hidden),
        activation_class=ACTIVATION[cfg.model.activation],
    )
    return ValueOperator(net, in_keys=["observation", "action"])


def make_sac_loss(cfg: TrainConfig, actor, qvalue, env) -> tuple[SACLoss, SoftUpdate]:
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
    def adam(params):
        return torch.optim.Adam(params, lr=cfg.optim.lr, weight_decay=cfg.optim.weight_decay)

    return {
        "actor": adam(loss.actor_network_params.flatten_keys().values()),
        "critic": adam(loss.qvalue_network_params.flatten_keys().values()),
        "alpha": torch.optim.Adam([loss.log_alpha], lr=cfg.optim.lr),
    }


def make_algorithm(cfg: TrainConfig, env, actor):
    """``algo`` group -> the update rule: SAC (off-policy) or PPO (on-policy)."""
    from rlctl.train.ppo import PpoAlgorithm
    from rlctl.train.sac import SacAlgorithm

    return {"sac": SacAlgorithm, "ppo": PpoAlgorithm}[cfg.algo.name](cfg, env, actor)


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


def make_replay_buffer(cfg: TrainConfig) -> TensorDictReplayBuffer:
    return TensorDictReplayBuffer(
        storage=LazyTensorStorage(cfg.replay_buffer.size),
        batch_size=cfg.algo.batch_size,
    )
