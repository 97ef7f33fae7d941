"""The training loop: collect with many envs, let the algorithm update, log, evaluate.

Read top to bottom like CleanRL: build, (resume), then one iteration per collected batch:
update (SAC: replay buffer at a fixed update-to-data ratio; PPO: GAE + epochs), log,
evaluate, checkpoint.
"""

from __future__ import annotations

import csv
import math
import time
from dataclasses import replace
from pathlib import Path

import torch
from omegaconf import OmegaConf
from tqdm import tqdm

from rlctl.config import EvalConfig, RecordSpec
from rlctl.controllers.rl import rl_controller
from rlctl.evaluate.report import summarize
from rlctl.evaluate.runner import evaluate
from rlctl.io import atomic_write_text
from rlctl.train import checkpoint as ckpt
from rlctl.train.builders import make_actor, make_algorithm, make_collector, make_train_env
from rlctl.train.schema import TrainConfig

HEAD_FIELDS = ["frames", "updates"]
TAIL_FIELDS = [
    "episode_reward",
    "episodes",
    "eval_scenario",
    "eval_approach_speed",
    "eval_compliant",
    "wall_time",
    "eval_time",
]


def eval_config(cfg: TrainConfig, scenarios, controllers, episodes, record=0) -> EvalConfig:
    return EvalConfig(
        env=cfg.env,
        control=cfg.control,
        safeguards=cfg.safeguards,
        reward=cfg.reward,
        scenario=cfg.scenario,
        scenarios=list(scenarios),
        controllers=list(controllers),
        episodes=episodes,
        seed=cfg.seed,
        zigzag_threshold=cfg.zigzag_threshold,
        record=RecordSpec(episodes=record),
        progress=False,
    )


def evaluate_actor(cfg: TrainConfig, actor, scenarios, episodes) -> dict:
    """Mean approach speed and compliance of the deterministic actor per scenario."""
    policies = {"rl": lambda scenario, seed: rl_controller(actor, cfg, cfg.env.limits())}
    rows, _ = evaluate(eval_config(cfg, scenarios, ["rl"], episodes), policies)
    return {s: v["rl"] for s, v in summarize(rows).items()}


class TrainCsv:
    """train.csv, one row per batch; on resume it is cut back to the checkpoint's frames.

    Each row also goes to a TorchRL logger (``logger.backend``: csv, tensorboard, wandb,
    mlflow) under ``run_dir/logs``.
    """

    def __init__(self, path: Path, resume_frames: int | None, fields: list[str], backend="csv"):
        from torchrl.record.loggers import get_logger

        self.path, self.fields = path, fields
        self.logger = get_logger(
            backend, logger_name=str(path.parent / "logs"), experiment_name="train"
        )
        rows = []
        if resume_frames is not None and path.exists():
            with open(path, newline="") as f:
                rows = [r for r in csv.DictReader(f) if int(r["frames"]) <= resume_frames]
        self.rows = rows
        self._flush()

    def append(self, row: dict) -> None:
        self.rows.append({k: row.get(k, "") for k in self.fields})
        self._flush()
        for key, value in row.items():
            if key != "frames" and key != "eval_scenario" and value != "":
                self.logger.log_scalar(key, float(value), step=int(row["frames"]))

    def _flush(self) -> None:
        lines = [",".join(self.fields)]
        lines += [",".join(str(r[k]) for k in self.fields) for r in self.rows]
        atomic_write_text(self.path, "\n".join(lines) + "\n")


class EpisodeReturns:
    """Undiscounted return of each env's running episode; hands back those that end."""

    def __init__(self, num_envs: int):
        self.running = torch.zeros(num_envs)

    def add_batch(self, reward: torch.Tensor, done: torch.Tensor) -> list[float]:
        finished = []
        steps = reward.shape[-2]  # [..., time, 1]: any leading env/worker dims
        reward, done = reward.reshape(-1, steps), done.reshape(-1, steps)
        for t in range(reward.shape[1]):
            self.running += reward[:, t]
            ended = done[:, t]
            finished += self.running[ended].tolist()
            self.running[ended] = 0.0
        return finished


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def train(cfg: TrainConfig, run_dir: Path) -> dict:
    """Train, checkpoint, evaluate; returns the final evaluation summary."""
    run_dir.mkdir(parents=True, exist_ok=True)
    # what defines the run: the config without the way it was launched
    config_yaml = OmegaConf.to_yaml(OmegaConf.structured(replace(cfg, resume=None, progress=True)))
    torch.manual_seed(cfg.seed)
    env = make_train_env(cfg)
    actor = make_actor(cfg, env)
    with torch.no_grad():  # materialise lazy shapes
        actor(env.reset())
    algo = make_algorithm(cfg, env, actor)
    frames = updates = 0
    best = -math.inf
    wall0 = eval_time = 0.0

    resume_from = ckpt.latest_checkpoint(Path(cfg.resume)) if cfg.resume else None
    if cfg.resume and resume_from is None:
        raise ckpt.CheckpointError(f"resume={cfg.resume}: no checkpoints/latest in it")
    if resume_from is not None:
        state = ckpt.load_checkpoint(resume_from)
        if state["config"] != config_yaml:
            raise ckpt.CheckpointError(
                f"resume={cfg.resume}: its config differs from this run's; resume with the "
                "same overrides (see its .hydra/overrides.yaml)"
            )
        algo.load_state_dict(state)
        algo.load_buffer(resume_from / "replay_buffer")
        frames, updates, best, wall0 = (
            state["frames"],
            state["updates"],
            state["best"],
            state["wall"],
        )
        eval_time = state.get("eval_time", 0.0)
        torch.set_rng_state(state["torch_rng"])
        env.base_env.rng.set_state(state["env_rng"])
    fields = [*HEAD_FIELDS, *algo.metric_keys, *TAIL_FIELDS]
    log = TrainCsv(
        run_dir / "train.csv", frames if resume_from else None, fields, cfg.logger.backend
    )

    remaining = cfg.collector.total_frames - frames
    if remaining > 0:
        collector = make_collector(
            cfg, env, actor, remaining, max(0, algo.init_random_frames - frames)
        )
        collector.set_seed(cfg.seed + frames)
        bar = tqdm(
            total=cfg.collector.total_frames,
            initial=frames,
            unit="frame",
            disable=not cfg.progress,
            desc="train",
        )
        start = time.perf_counter() - wall0
        next_eval = (frames // cfg.eval.interval_frames + 1) * cfg.eval.interval_frames
        next_ckpt = (frames // cfg.checkpoint_interval + 1) * cfg.checkpoint_interval
        last_eval = ""
        returns = EpisodeReturns(cfg.collector.num_envs)
        for data in collector:
            t0, row_updates_before = time.perf_counter(), updates
            n = data.numel()
            frames += n
            n_updates, metrics = algo.update(data, frames)
            updates += n_updates
            row = {"frames": frames, **{k: _fmt(v) for k, v in metrics.items()}}
            finished = returns.add_batch(data["next", "reward"], data["next", "done"])
            row["updates"] = updates
            row["episodes"] = len(finished)
            if finished:
                row["episode_reward"] = _fmt(sum(finished) / len(finished))
            if frames >= next_eval or frames >= cfg.collector.total_frames:
                next_eval += cfg.eval.interval_frames
                t_eval = time.perf_counter()
                result = evaluate_actor(cfg, actor, cfg.eval.scenarios, cfg.eval.episodes)
                eval_time += time.perf_counter() - t_eval
                head = cfg.eval.scenarios[0]
                row.update(
                    eval_scenario=head,
                    eval_approach_speed=_fmt(result[head]["mean_approach_speed"]),
                    eval_compliant=int(result[head]["compliant"]),
                )
                last_eval = f"{head} {result[head]['mean_approach_speed']:.1f} m/s"
                score = (
                    result[head]["mean_approach_speed"] if result[head]["compliant"] else -math.inf
                )
                if score > best:
                    best = score
                    ckpt.save_policy(
                        run_dir / "best_policy.pt",
                        actor_state=actor.state_dict(),
                        config_yaml=config_yaml,
                        info={"frames": frames, "eval": result},
                    )
            row["wall_time"] = _fmt(time.perf_counter() - start)
            row["eval_time"] = _fmt(eval_time)  # of wall_time, spent in periodic evals
            log.append(row)
            collector.update_policy_weights_()
            bar.update(n)
            rate = (updates - row_updates_before) / max(time.perf_counter() - t0, 1e-9)
            bar.set_postfix_str(f"updates {updates} ({rate:.0f}/s) eval {last_eval}")
            if frames >= next_ckpt or frames >= cfg.collector.total_frames:
                next_ckpt += cfg.checkpoint_interval
                ckpt.save_checkpoint(
                    run_dir,
                    frames,
                    {
                        "config": config_yaml,
                        **algo.state_dict(),
                        "frames": frames,
                        "updates": updates,
                        "best": best,
                        "wall": time.perf_counter() - start,
                        "eval_time": eval_time,
                        "torch_rng": torch.get_rng_state(),
                        "env_rng": env.base_env.rng.get_state(),
                    },
                    algo.dump_buffer,
                )
        collector.shutdown()
        bar.close()
    ckpt.save_policy(
        run_dir / "policy.pt",
        actor_state=actor.state_dict(),
        config_yaml=config_yaml,
        info={"frames": frames},
    )
    from rlctl.record.plots import learning_curve

    learning_curve(run_dir / "learning_curve.png", run_dir / "train.csv")
    return final_evaluation(cfg, run_dir)


def final_evaluation(cfg: TrainConfig, run_dir: Path) -> dict:
    """An ``rlctl eval`` of the best (else last) policy against the baselines, in run_dir/eval."""
    from rlctl.controllers.rl import load_rl_controller
    from rlctl.evaluate.job import run_eval

    def factory(scenario, seed):
        return load_rl_controller(run_dir, cfg.env.limits())[0]

    ecfg = eval_config(
        cfg, cfg.eval.final_scenarios, cfg.eval.final_controllers, cfg.eval.final_episodes, record=2
    )
    return run_eval(replace(ecfg, progress=cfg.progress), run_dir / "eval", {"rl": factory})
