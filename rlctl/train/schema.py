"""Typed schema of ``rlctl train``: one dataclass per YAML group, one builder per group."""

from __future__ import annotations

from dataclasses import dataclass, field

from rlctl.config import EnvSpec, RewardSpec, _require, validate_env, validate_scenario
from rlctl.controllers.baselines import ControlSpec
from rlctl.controllers.safeguards import SafeguardSpec
from rlctl.sim.scenario import ScenarioSpec


@dataclass
class VariantSpec:
    """``variant``: what the network decides."""

    name: str = "full_action"
    heading_only: bool = False
    """The network outputs the heading only; the speed safeguard sets the speed."""
    safeguards: bool = False
    """Put the safeguards on the env's action path (during training and evaluation)."""


@dataclass
class AlgoSpec:
    """``algo``: the loss. SAC fields, then PPO fields."""

    name: str = "sac"
    gamma: float = 0.99
    tau: float = 0.005
    alpha_init: float = 1.0
    target_entropy: float | None = None
    """SAC entropy target; None = -dim(action) (TorchRL's "auto"). Lower = less noise."""
    batch_size: int = 256
    utd_ratio: float = 0.05
    """Gradient updates per collected frame."""
    clip_epsilon: float = 0.2
    gae_lambda: float = 0.95
    ppo_epochs: int = 4
    entropy_coef: float = 0.001


@dataclass
class ModelSpec:
    hidden: list[int] = field(default_factory=lambda: [128, 128])
    activation: str = "relu"


@dataclass
class CollectorSpec:
    num_envs: int = 64
    frames_per_batch: int = 1024
    total_frames: int = 200_000
    init_random_frames: int = 5000
    workers: int = 1
    """Collector processes (torchrl ``MultiSyncCollector`` when > 1), num_envs split evenly."""


@dataclass
class ReplayBufferSpec:
    size: int = 300_000


@dataclass
class OptimSpec:
    lr: float = 3e-4
    weight_decay: float = 0.0


@dataclass
class LoggerSpec:
    backend: str = "csv"
    """csv | tensorboard | wandb | mlflow (torchrl loggers; the latter need their package)."""


@dataclass
class TrainEvalSpec:
    interval_frames: int = 50_000
    episodes: int = 100
    scenarios: list[str] = field(default_factory=lambda: ["spawn_ahead", "catch_up"])
    final_episodes: int = 500
    final_scenarios: list[str] = field(
        default_factory=lambda: ["catch_up", "spawn_ahead", "full_trajectory"]
    )
    final_controllers: list[str] = field(default_factory=lambda: ["rl", "proportional", "pursuit"])


@dataclass
class TrainConfig:
    env: EnvSpec = field(default_factory=EnvSpec)
    reward: RewardSpec = field(default_factory=RewardSpec)
    control: ControlSpec = field(default_factory=ControlSpec)
    safeguards: SafeguardSpec = field(default_factory=SafeguardSpec)
    scenario: dict[str, ScenarioSpec] = field(default_factory=dict)
    train_scenario: str = "train"
    variant: VariantSpec = field(default_factory=VariantSpec)
    algo: AlgoSpec = field(default_factory=AlgoSpec)
    model: ModelSpec = field(default_factory=ModelSpec)
    collector: CollectorSpec = field(default_factory=CollectorSpec)
    replay_buffer: ReplayBufferSpec = field(default_factory=ReplayBufferSpec)
    optim: OptimSpec = field(default_factory=OptimSpec)
    logger: LoggerSpec = field(default_factory=LoggerSpec)
    eval: TrainEvalSpec = field(default_factory=TrainEvalSpec)
    seed: int = 0
    checkpoint_interval: int = 20_000
    """Frames between two checkpoints."""
    resume: str | None = None
    """A run directory to continue."""
    progress: bool = True
    zigzag_threshold: float = 5.0


def validate_train(cfg: TrainConfig) -> None:
    validate_env(cfg.env)
    for name, sc in cfg.scenario.items():
        validate_scenario(f"scenario.{name}", sc, cfg.env)
    names = sorted(cfg.scenario)
    _require(
        cfg.train_scenario in cfg.scenario, "train_scenario", cfg.train_scenario, f"one of {names}"
    )
    for key in ("eval.scenarios", "eval.final_scenarios"):
        for name in getattr(cfg.eval, key.split(".")[1]):
            _require(name in cfg.scenario, key, name, f"one of {names}")
    _require(cfg.algo.name in ("sac", "ppo"), "algo.name", cfg.algo.name, "sac or ppo")
    _require(
        not cfg.variant.heading_only or cfg.variant.safeguards,
        "variant.heading_only",
        True,
        "only with variant.safeguards=true (the speed safeguard sets the speed)",
    )
    c = cfg.collector
    for key in ("num_envs", "frames_per_batch", "total_frames"):
        _require(getattr(c, key) >= 1, f"collector.{key}", getattr(c, key), ">= 1")
    _require(c.workers >= 1, "collector.workers", c.workers, ">= 1")
    _require(
        c.num_envs % c.workers == 0,
        "collector.num_envs",
        c.num_envs,
        f"a multiple of collector.workers={c.workers}",
    )
    _require(
        c.frames_per_batch % c.num_envs == 0,
        "collector.frames_per_batch",
        c.frames_per_batch,
        f"a multiple of collector.num_envs={c.num_envs}",
    )
    _require(0 < cfg.algo.gamma < 1, "algo.gamma", cfg.algo.gamma, "in (0, 1)")
    # a batch must fit in what it is drawn from: the replay buffer (SAC) or one batch (PPO)
    pool, pool_key = (
        (cfg.replay_buffer.size, "replay_buffer.size")
        if cfg.algo.name == "sac"
        else (c.frames_per_batch, "collector.frames_per_batch")
    )
    _require(
        1 <= cfg.algo.batch_size <= pool,
        "algo.batch_size",
        cfg.algo.batch_size,
        f"in [1, {pool_key}={pool}]",
    )
    if cfg.algo.name == "ppo":
        _require(
            0 < cfg.algo.clip_epsilon < 1, "algo.clip_epsilon", cfg.algo.clip_epsilon, "in (0, 1)"
        )
        _require(0 < cfg.algo.gae_lambda <= 1, "algo.gae_lambda", cfg.algo.gae_lambda, "in (0, 1]")
        _require(cfg.algo.ppo_epochs >= 1, "algo.ppo_epochs", cfg.algo.ppo_epochs, ">= 1")
    _require(cfg.algo.utd_ratio > 0, "algo.utd_ratio", cfg.algo.utd_ratio, "> 0")
    _require(cfg.optim.lr > 0, "optim.lr", cfg.optim.lr, "> 0")
    _require(len(cfg.model.hidden) >= 1, "model.hidden", cfg.model.hidden, "at least one layer")
    _require(
        cfg.model.activation in ACTIVATIONS,
        "model.activation",
        cfg.model.activation,
        f"one of {sorted(ACTIVATIONS)}",
    )
    _require(
        cfg.logger.backend in ("csv", "tensorboard", "wandb", "mlflow"),
        "logger.backend",
        cfg.logger.backend,
        "csv, tensorboard, wandb or mlflow",
    )
    _require(cfg.checkpoint_interval >= 1, "checkpoint_interval", cfg.checkpoint_interval, ">= 1")


ACTIVATIONS = {"relu", "tanh", "elu"}
