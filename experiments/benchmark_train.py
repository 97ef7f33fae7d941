"""Training speed: our TorchRL loop against Stable-Baselines3 SAC, same task.

    .venv/bin/pip install -c constraints.txt -e ".[sb3]"     # SB3, benchmark only
    .venv/bin/python experiments/benchmark_train.py [--sb3-budget SECONDS]

1. SAC updates/s of our loss (batch and networks of ``sac_heading_safeguards``), eager and
   with ``torch.compile`` on the update step; collector frames/s alone.
2. Time to threshold of ``rlctl train experiment=sac_heading_safeguards`` + ``TUNED``
   (for each of ``--ours-seeds``): wall clock until
   the periodic spawn-ahead eval (100 episodes) is compliant and >= 1.5x PROPORTIONAL's on
   the same episodes (eval every 5120 frames; eval time is not counted, on either side).
3. SB3 SAC with its defaults on ``rlctl/DroneFormation-v0`` (same scenario, same reward,
   heading-only action with the safeguards), evaluated by the same evaluator on the same
   episodes every ``--sb3-eval-every`` seconds, to the threshold or the wall-clock budget.

Writes ``experiments/results/benchmark_train.md``.
"""

from __future__ import annotations

import argparse
import csv
import os
import platform
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from tensordict.nn import TensorDictModule

import rlctl
from rlctl.envs.gym_env import ENV_ID
from rlctl.evaluate.report import summarize
from rlctl.evaluate.runner import evaluate
from rlctl.policies.learned import rl_controller
from rlctl.policies.networks import make_actor
from rlctl.schema.store import register_schemas
from rlctl.schema.train import TrainConfig, eval_config_for
from rlctl.train.algorithm import make_algorithm
from rlctl.train.builders import make_collector, make_train_env
from rlctl.train.loop import train

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "experiments" / "results" / "benchmark_train.md"
EXPERIMENT = "sac_heading_safeguards"
EVAL_EPISODES = 100
# Tuned for time to threshold (seeds 0-2, see experiments/results/benchmark_train.md): with
# 64 envs frames are cheap and updates dear, so half the experiment's update-to-data ratio
# at a higher learning rate. The shipped policy keeps the experiment file's values.
TUNED = ["algo.utd_ratio=0.05", "optim.lr=0.001"]


def train_config(*overrides) -> TrainConfig:
    register_schemas()
    conf = str(Path(rlctl.__file__).parent / "conf")
    with initialize_config_dir(config_dir=conf, version_base=None):
        cfg = compose(
            "train",
            overrides=[
                f"experiment={EXPERIMENT}",
                "progress=false",
                *overrides,
            ],
        )
    return OmegaConf.to_object(cfg)


def update_rates(cfg: TrainConfig) -> dict[str, float]:
    env = make_train_env(cfg)
    actor = make_actor(cfg)
    with torch.no_grad():
        actor(env.reset())
    algo = make_algorithm(cfg, env, actor)
    collector = make_collector(cfg, env, actor, 8 * cfg.collector.frames_per_batch, 10**9, cfg.seed)
    start = time.perf_counter()
    frames = 0
    for data in collector:
        algo.store(data)
        frames += data.numel()
    collect_fps = frames / (time.perf_counter() - start)
    collector.shutdown()
    collect_fps_2 = collect_rate(replace(cfg, collector=replace(cfg.collector, workers=2)), actor)

    step = algo.update_step  # the very update the trainer runs

    def rate(fn, n=300) -> float:
        for _ in range(10):
            fn(algo.buffer.sample())
        t = time.perf_counter()
        for _ in range(n):
            fn(algo.buffer.sample())
        return n / (time.perf_counter() - t)

    eager = rate(step)
    t = time.perf_counter()
    compiled_step = torch.compile(step)
    compiled_step(algo.buffer.sample())
    compile_s = time.perf_counter() - t
    compiled = rate(compiled_step)
    return {
        "collect_fps": collect_fps,
        "collect_fps_2": collect_fps_2,
        "eager": eager,
        "compiled": compiled,
        "compile_s": compile_s,
    }


def collect_rate(cfg: TrainConfig, actor, batches: int = 8) -> float:
    """Frames/s of the collector alone, after its first batch (worker start-up)."""
    total = (batches + 1) * cfg.collector.frames_per_batch
    in_process = cfg.collector.workers == 1 and cfg.collector.backend == "local"
    env = make_train_env(cfg) if in_process else None  # workers build their own
    collector = make_collector(cfg, env, actor, total, 0, cfg.seed)
    it = iter(collector)
    next(it)
    start, frames = time.perf_counter(), 0
    for data in it:
        frames += data.numel()
    rate = frames / (time.perf_counter() - start)
    collector.shutdown()
    return rate


def proportional_speed(cfg: TrainConfig) -> float:
    rows, _ = evaluate(eval_config_for(cfg, ["spawn_ahead"], ["proportional"], EVAL_EPISODES))
    return summarize(rows)["spawn_ahead"]["proportional"]["mean_approach_speed"]


def ours_to_threshold(cfg: TrainConfig, threshold: float, run_dir: Path) -> dict:
    train(cfg, run_dir)
    with open(run_dir / "train.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    last = rows[-1]
    hit = next(
        (
            r
            for r in rows
            if r["eval_approach_speed"]
            and r["eval_compliant"] == "1"
            and float(r["eval_approach_speed"]) >= threshold
        ),
        None,
    )
    return {
        "frames": int(hit["frames"]) if hit else None,
        # training time: periodic evals excluded, as they are from SB3's clock below
        "seconds": float(hit["wall_time"]) - float(hit["eval_time"]) if hit else None,
        "speed": float(hit["eval_approach_speed"]) if hit else None,
        "total_frames": int(last["frames"]),
        "total_updates": int(last["updates"]),
        "total_seconds": float(last["wall_time"]) - float(last["eval_time"]),
    }


class Sb3Actor(torch.nn.Module):
    def __init__(self, model):
        super().__init__()
        self.model = model

    def forward(self, observation):
        with torch.no_grad():
            return self.model.policy.actor(observation, deterministic=True)


def sb3_to_threshold(cfg: TrainConfig, threshold: float, budget: float, every: float) -> dict:
    import gymnasium
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback

    reward = OmegaConf.to_container(OmegaConf.structured(cfg.reward))
    env = gymnasium.make(ENV_ID, scenario=cfg.train_scenario, reward=reward, heading_only=True)
    model = SAC("MlpPolicy", env, seed=cfg.seed, device="cpu", verbose=0)
    actor = TensorDictModule(Sb3Actor(model), in_keys=["observation"], out_keys=["action"])
    controller = rl_controller(actor, cfg, cfg.env.limits())
    evals: list[tuple[float, int, float, bool]] = []

    class Checkpoints(BaseCallback):
        def _on_training_start(self):
            self.start = time.perf_counter()
            self.eval_time = 0.0
            self.next = every

        def _on_step(self) -> bool:
            elapsed = time.perf_counter() - self.start - self.eval_time
            if elapsed < self.next:
                return True
            self.next += every
            t = time.perf_counter()
            ecfg = eval_config_for(cfg, ["spawn_ahead"], ["rl"], EVAL_EPISODES)
            rows, _ = evaluate(ecfg, {"rl": lambda s, seed: controller})
            s = summarize(rows)["spawn_ahead"]["rl"]
            evals.append((elapsed, self.num_timesteps, s["mean_approach_speed"], s["compliant"]))
            self.eval_time += time.perf_counter() - t
            met = s["compliant"] and s["mean_approach_speed"] >= threshold
            return not met and elapsed < budget

    start = time.perf_counter()
    model.learn(total_timesteps=10**9, callback=Checkpoints())
    hit = next((e for e in evals if e[3] and e[2] >= threshold), None)
    return {
        "evals": evals,
        "seconds": hit[0] if hit else None,
        "frames": hit[1] if hit else None,
        "total_frames": model.num_timesteps,
        "total_updates": model._n_updates,
        "total_seconds": time.perf_counter() - start,
    }


def report(args, cfg, prop, rates, per_seed, ours, sb3) -> list[str]:
    """benchmark_train.md: the side-by-side table, per-seed times, our loop in isolation."""
    threshold = 1.5 * prop

    def fmt(x, unit="", digits=0):
        return "not reached" if x is None else f"{x:.{digits}f}{unit}"

    speedup = (
        f"{sb3['seconds'] / ours['seconds']:.1f}x"
        if ours["seconds"] and sb3["seconds"]
        else (
            f"> {sb3['total_seconds'] / ours['seconds']:.1f}x (SB3 did not reach it)"
            if ours["seconds"]
            else "n/a"
        )
    )
    return [
        "# Training speed: rlctl (TorchRL) vs Stable-Baselines3 SAC",
        "",
        f"Command: `.venv/bin/python experiments/benchmark_train.py --ours-frames "
        f"{args.ours_frames} --ours-seeds {' '.join(map(str, args.ours_seeds))} "
        f"--sb3-budget {args.sb3_budget:g}`; {platform.machine()}, "
        f"{os.cpu_count()} cores, torch {torch.__version__}, no GPU. Task: "
        f"`{EXPERIMENT}` (train scenario, closing reward, heading-only + safeguards). "
        f"Threshold: spawn-ahead eval ({EVAL_EPISODES} episodes, seed {cfg.seed}) compliant "
        f"and >= 1.5 x PROPORTIONAL = 1.5 x {prop:.1f} = {threshold:.1f} m/s.",
        "",
        "| | rlctl (TorchRL SACLoss) | SB3 SAC (defaults) |",
        "|---|---|---|",
        f"| envs per collector batch | {cfg.collector.num_envs} | 1 |",
        f"| update-to-data ratio, learning rate | {cfg.algo.utd_ratio}, {cfg.optim.lr} | "
        "1 (train_freq 1), 0.0003 |",
        f"| seed | {cfg.seed} | {cfg.seed} |",
        f"| networks | {cfg.model.hidden} | [256, 256] |",
        f"| time to threshold (s) | {fmt(ours['seconds'], digits=1)} | "
        f"{fmt(sb3['seconds'], digits=1)} |",
        f"| frames at threshold | {fmt(ours['frames'])} | {fmt(sb3['frames'])} |",
        f"| frames / updates / seconds of the whole run | {ours['total_frames']} / "
        f"{ours['total_updates']} / {ours['total_seconds']:.0f} | {sb3['total_frames']} / "
        f"{sb3['total_updates']} / {sb3['total_seconds']:.0f} |",
        f"| frames/s (training, with updates) | {ours['total_frames'] / ours['total_seconds']:.0f}"
        f" | {sb3['total_frames'] / sb3['total_seconds']:.0f} |",
        f"| updates/s (training) | {ours['total_updates'] / ours['total_seconds']:.0f} | "
        f"{sb3['total_updates'] / sb3['total_seconds']:.0f} |",
        "",
        f"Time-to-threshold speed-up of rlctl over SB3 (seed {cfg.seed}): **{speedup}**.",
        "",
        "rlctl on each seed (seed: seconds to threshold, frames; each seed against 1.5 x "
        "PROPORTIONAL on its own eval episodes): "
        + "; ".join(
            f"{seed}: {fmt(r['seconds'], ' s', 1)}, {fmt(r['frames'])}"
            for seed, r in per_seed.items()
        )
        + (
            f". Slowest seed vs SB3 seed {cfg.seed}: "
            f"{sb3['seconds'] / max(r['seconds'] for r in per_seed.values()):.1f}x."
            if sb3["seconds"] and all(r["seconds"] for r in per_seed.values())
            else "."
        ),
        "",
        "Our loop in isolation (same config):",
        "",
        f"- collector alone (no updates, {cfg.collector.num_envs} envs): "
        f"{rates['collect_fps']:.0f} frames/s",
        f"- SAC update (batch {cfg.algo.batch_size}): {rates['eager']:.0f} updates/s eager, "
        f"{rates['compiled']:.0f} updates/s with torch.compile "
        f"(compile {rates['compile_s']:.0f} s)",
        f"- collector with 2 worker processes (`collector.workers=2`, MultiSyncCollector): "
        f"{rates['collect_fps_2']:.0f} frames/s",
        "",
        "SB3 periodic evals (training seconds, frames, spawn-ahead m/s, compliant): "
        + "; ".join(f"{t:.0f} s, {n}, {v:.1f}, {c}" for t, n, v, c in sb3["evals"]),
        "",
    ]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--ours-frames", type=int, default=61_440)
    parser.add_argument("--ours-seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--sb3-budget", type=float, default=600.0)
    parser.add_argument("--sb3-eval-every", type=float, default=20.0)
    parser.add_argument("--out", default=str(RESULTS))
    args = parser.parse_args()
    cfg = train_config(
        f"collector.total_frames={args.ours_frames}",
        "eval.interval_frames=5120",
        f"eval.episodes={EVAL_EPISODES}",
        "eval.final_episodes=100",
        "eval.final_scenarios=[spawn_ahead]",
        "eval.final_controllers=[rl,proportional]",
        *TUNED,
    )
    prop = proportional_speed(cfg)
    threshold = 1.5 * prop
    rates = update_rates(cfg)
    per_seed = {}
    for seed in args.ours_seeds:
        with tempfile.TemporaryDirectory() as tmp:
            seeded = replace(cfg, seed=seed)  # its evals run that seed's episodes, so does PROP
            seed_threshold = 1.5 * proportional_speed(seeded)
            per_seed[seed] = ours_to_threshold(seeded, seed_threshold, Path(tmp) / "run")
    ours = per_seed.get(cfg.seed) or next(iter(per_seed.values()))
    sb3 = sb3_to_threshold(cfg, threshold, args.sb3_budget, args.sb3_eval_every)

    lines = report(args, cfg, prop, rates, per_seed, ours, sb3)
    Path(args.out).write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
