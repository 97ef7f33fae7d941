"""One builder per config group, in the spirit of TorchRL's sota-implementations/sac."""

from __future__ import annotations

import socket
import warnings
from functools import partial

import torch
from torchrl.collectors import Collector
from torchrl.envs import RewardSum, TransformedEnv
from torchrl.modules import MLP, ValueOperator

from rlctl.envs.build import make_env
from rlctl.output.console import say
from rlctl.policies.networks import ACTIVATION
from rlctl.schema.checks import ConfigError
from rlctl.schema.device import resolve_device
from rlctl.schema.train import RaySpec, TrainConfig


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
        device=resolve_device(cfg.device),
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


ROUNDING_WARNINGS = (
    r"total_frames \(\d+\) is not exactly divisible by frames_per_batch",
    r"init_random_frames \(\d+\) is not exactly a multiple of frames_per_batch",
)
"""TorchRL's warnings that it collects whole batches: ``make_collector`` says it once itself."""


def whole_batches(frames: int, batch: int) -> int:
    """``frames`` rounded up to whole batches: what a TorchRL collector collects (its total
    and its random-action frames alike)."""
    return -(-frames // batch) * batch


def make_collector(
    cfg: TrainConfig, env, actor, total_frames: int, init_random_frames: int, worker_seed: int
):
    """TorchRL's ``Collector``: in process over ``env``, or ``collector.workers`` collectors.

    Workers (processes, or Ray actors with ``collector.backend=ray``) each step their own
    batched env of ``num_envs / workers`` drones; worker k's env and torch RNG (its
    exploration noise) are seeded ``worker_seed + k`` where it is built. Batches come back
    stacked ``[workers, envs, time]``; ``frames_per_batch`` counts all workers' frames once.
    Frame counts are rounded up to whole batches, as TorchRL collects: one line says so
    (in place of TorchRL's two UserWarnings, which the shipped recipes would print on
    every run, and which tell a user of such a recipe nothing to change).
    """
    batch = cfg.collector.frames_per_batch
    whole = [whole_batches(n, batch) for n in (total_frames, init_random_frames)]
    random_frames = min(whole[1], whole[0])
    if whole != [total_frames, init_random_frames]:
        # a Ray worker rounds its own share of the random frames: not said for Ray
        told = random_frames and cfg.collector.backend != "ray"
        random = f", the first {random_frames} with random actions" if told else ""
        say(
            f"collecting {whole[0]} frames ({total_frames} to go, whole batches of {batch}){random}"
        )
    with warnings.catch_warnings():
        for message in ROUNDING_WARNINGS:
            warnings.filterwarnings("ignore", message=message, category=UserWarning)
        return _collector(cfg, env, actor, total_frames, init_random_frames, worker_seed)


def _collector(cfg, env, actor, total_frames, init_random_frames, worker_seed):
    """``make_collector``'s collector itself, in process or over workers."""
    c = cfg.collector
    common = dict(
        frames_per_batch=c.frames_per_batch,
        total_frames=total_frames,
        init_random_frames=init_random_frames,
    )
    if c.backend == "local" and c.workers == 1:
        # the actor needs no env transform of its own: say so, rather than be warned (0.14)
        return Collector(env, actor, auto_register_policy_transforms=False, **common)
    per = c.num_envs // c.workers
    env_fns = [partial(_worker_env, cfg, per, worker_seed + k) for k in range(c.workers)]
    options = {}
    if c.backend == "ray":
        connect_ray(c.ray)
        options = {"remote_configs": {"num_cpus": c.ray.cpus_per_worker, "num_gpus": 0}}
    backend = "ray" if c.backend == "ray" else "process"
    return Collector(
        env_fns,
        actor,
        backend=backend,
        num_collectors=c.workers,
        sync=True,
        backend_options=options or None,
        **common,
    )


def _worker_env(cfg: TrainConfig, num_envs: int, seed: int):
    """A worker's env, built in the worker: seeds its torch RNG too, which no TorchRL
    backend does for a Ray actor (every actor would draw the same exploration noise)."""
    torch.manual_seed(seed)
    return make_train_env(cfg, num_envs, seed)


def connect_ray(spec: RaySpec) -> None:
    """Join the Ray cluster ``spec.address`` names (once per process); a cluster that cannot
    be reached or refuses us is the user's to fix: a ``ConfigError`` naming the address."""
    # the optional extra: only a run with collector.backend=ray imports it
    import ray

    if ray.is_initialized():
        return
    _probe(spec.address)
    try:
        ray.init(address=spec.address, log_to_driver=False, configure_logging=False)
    except Exception as err:  # ConnectionError, AuthenticationError, ...: all end the run
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ConfigError(
            f"collector.ray.address={spec.address!r} is invalid: allowed a Ray cluster this "
            f"process can join ({first})"
        ) from None


def _probe(address: str | None) -> None:
    """A ``HOST:PORT`` nothing listens on fails now: ``ray.init`` would retry for minutes."""
    if not address or "://" in address:
        return  # None, "auto", "local", ray://...: Ray resolves those itself
    host, _, port = address.rpartition(":")
    host = host.strip("[]")  # [::1]:6379
    if not host or not port.isdigit():
        return
    try:
        socket.create_connection((host, int(port)), timeout=5).close()
    except OSError as err:
        raise ConfigError(
            f"collector.ray.address={address!r} is invalid: allowed a running Ray cluster's "
            f"HOST:PORT (nothing answers there: {err.strerror or err})"
        ) from None
