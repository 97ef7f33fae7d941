"""The training loop: collect with many envs, let the algorithm update, log, evaluate.

Read top to bottom like CleanRL: build, (resume), then one iteration per collected batch:
update (SAC: replay buffer at a fixed update-to-data ratio; PPO: GAE + epochs), log,
evaluate, checkpoint. ``RunState``, the algorithm's ``state_dict``, the RNG state and the
episodes in flight (``rlctl.train.in_flight``) are what a checkpoint stores, so a resumed
run continues bit for bit.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import torch

from rlctl.evaluate.job import run_eval
from rlctl.evaluate.report import summarize
from rlctl.evaluate.runner import evaluate
from rlctl.output.progress import progress
from rlctl.policies.files import tree_to
from rlctl.policies.learned import rl_controller
from rlctl.policies.networks import make_actor
from rlctl.record.plots import learning_curve
from rlctl.schema.train import TrainConfig, eval_config_for
from rlctl.train import checkpoint as ckpt
from rlctl.train import in_flight
from rlctl.train.algorithm import make_algorithm
from rlctl.train.builders import make_collector, make_train_env, whole_batches
from rlctl.train.log import TrainCsv, fmt, hyperparameters, run_name


@dataclass
class RunState:
    """The loop's counters: with the algorithm and the RNG states, a checkpoint's content."""

    frames: int = 0
    updates: int = 0
    best: float = -math.inf
    """Best compliant periodic-eval approach speed so far (``best_policy.pt``)."""
    wall: float = 0.0
    """Wall-clock seconds of training so far, periodic evaluations included."""
    eval_time: float = 0.0
    """Of ``wall``, the seconds spent in periodic evaluations."""


def evaluate_actor(cfg: TrainConfig, actor, scenarios, episodes) -> dict:
    """Mean approach speed and compliance of the deterministic actor per scenario."""
    overrides = {"rl": lambda scenario, seed: rl_controller(actor, cfg, cfg.env.limits())}
    rows, _ = evaluate(eval_config_for(cfg, scenarios, ["rl"], episodes), overrides)
    return {s: v["rl"] for s, v in summarize(rows).items()}


class Trainer:
    """One training run in ``run_dir``: builds everything, resumes, iterates, saves."""

    def __init__(self, cfg: TrainConfig, run_dir: Path):
        self.cfg, self.run_dir = cfg, run_dir
        self.config_yaml = ckpt.run_config_yaml(cfg)
        torch.manual_seed(cfg.seed)
        self.env = make_train_env(cfg)
        self.actor = make_actor(cfg).to(self.env.device)
        with torch.no_grad():  # one sampled action: keeps the seeded RNG stream of every run
            self.actor(self.env.reset())
        self.algo = make_algorithm(cfg, self.env, self.actor)
        self.state = RunState()
        self.resumed = self._resume()
        fields = ["frames", "updates", *self.algo.metric_keys, *TrainCsv.TAIL_FIELDS]
        resumed_frames = self.state.frames if self.resumed else None
        logging = {
            "backend": cfg.logger.backend,
            "run_name": run_name(run_dir, cfg.variant.name, cfg.algo.name, cfg.seed),
            "hparams": hyperparameters(self.config_yaml),
        }
        self.log = TrainCsv(run_dir / "train.csv", resumed_frames, fields, logging)

    def _resume(self) -> bool:
        cfg = self.cfg
        if not cfg.resume:
            return False
        path, saved = ckpt.resume_from(Path(cfg.resume), self.config_yaml)
        ckpt.restore_best_policy(path, self.run_dir)
        self.algo.load_state_dict(saved)
        self.algo.load_buffer(path / "replay_buffer")
        self.state = RunState(**{k: saved.get(k, v) for k, v in asdict(RunState()).items()})
        self._saved_rng = saved["torch_rng"], saved.get("cuda_rng")
        self._in_flight = saved.get("in_flight")
        return True

    def _start_collecting(self, collector) -> None:
        """Seed a fresh run; a resumed one gets back its episodes in flight and RNG state
        (after the collector is built: building it resets the env and may draw numbers)."""
        cfg, s = self.cfg, self.state
        in_process = in_flight.in_process(collector)
        if not self.resumed:
            if in_process:  # workers seed themselves where they are built
                collector.set_seed(cfg.seed)
            return
        if self._in_flight is None or not in_flight.restore(collector, self._in_flight):
            if in_process:
                collector.set_seed(cfg.seed + s.frames)
            print(
                f"warning: resume at {s.frames} frames starts new episodes (the checkpoint "
                "holds no episodes in flight): the run continues, not bit for bit",
                file=sys.stderr,
            )
        cpu_rng, cuda_rng = self._saved_rng
        torch.set_rng_state(cpu_rng)
        if cuda_rng is not None and self.env.device.type == "cuda":
            torch.cuda.set_rng_state(cuda_rng, self.env.device)

    def run(self) -> None:
        """Collect and update until ``collector.total_frames``, then save ``policy.pt``."""
        cfg, s = self.cfg, self.state
        remaining = cfg.collector.total_frames - s.frames
        if remaining > 0:
            random_frames = max(0, self.algo.init_random_frames - s.frames)
            # seeds moved on by the frames done: what a resume whose checkpoint holds no
            # episodes in flight starts from (one that holds them puts them back)
            worker_seed = cfg.seed + (s.frames if self.resumed else 0)
            collector = make_collector(
                cfg, self.env, self.actor, remaining, random_frames, worker_seed
            )
            self._start_collecting(collector)
            bar = self._progress_bar()
            self._start = time.perf_counter() - s.wall
            self._next_eval = self._next_multiple(cfg.eval.interval_frames)
            self._next_ckpt = self._next_multiple(cfg.checkpoint_interval)
            self._last_eval = ""
            for data in collector:
                self._iteration(data, collector, bar)
                if bar.total <= s.frames < cfg.collector.total_frames:  # random phase over
                    bar.close()
                    bar = self._progress_bar()
            collector.shutdown()
            bar.close()
        self._save_policy(self.run_dir / "policy.pt", {"frames": s.frames})
        learning_curve(self.run_dir / "learning_curve.png", self.run_dir / "train.csv")

    def _progress_bar(self):
        """The random-action frames, then the learning frames, each its own bar: the
        first phase runs many times faster, so one bar's ETA would be wrong in it."""
        cfg, s = self.cfg, self.state
        # the collector acts at random by whole batches
        random_end = whole_batches(self.algo.init_random_frames, cfg.collector.frames_per_batch)
        random_end = min(random_end, cfg.collector.total_frames)
        in_random = s.frames < random_end
        return progress(
            total=random_end if in_random else cfg.collector.total_frames,
            initial=s.frames,
            unit="frame",
            disable=not cfg.progress,
            desc="random actions" if in_random else "train",
        )

    def _next_multiple(self, interval: int) -> int:
        return (self.state.frames // interval + 1) * interval

    def _iteration(self, data, collector, bar) -> None:
        cfg, s = self.cfg, self.state
        t0, updates_before = time.perf_counter(), s.updates
        n = data.numel()
        s.frames += n
        n_updates, metrics = self.algo.update(data, s.frames)
        s.updates += n_updates
        row = {"frames": s.frames, **{k: fmt(v) for k, v in metrics.items()}}
        done = data["next", "done"]
        finished = data["next", "episode_reward"][done]
        row["updates"] = s.updates
        row["episodes"] = int(finished.numel())
        if finished.numel():
            row["episode_reward"] = fmt(sum(finished.tolist()) / finished.numel())
        last = s.frames >= cfg.collector.total_frames
        evals = None
        if s.frames >= self._next_eval or last:
            self._next_eval += cfg.eval.interval_frames
            columns, evals = self._periodic_eval()
            row.update(columns)
        row["wall_time"] = fmt(time.perf_counter() - self._start)
        row["eval_time"] = fmt(s.eval_time)  # of wall_time, spent in periodic evals
        self.log.append(row, evals)
        collector.update_policy_weights_()
        bar.update(n)
        rate = (s.updates - updates_before) / max(time.perf_counter() - t0, 1e-9)
        bar.set_postfix_str(f"updates {s.updates} ({rate:.0f}/s) eval {self._last_eval}")
        if s.frames >= self._next_ckpt or last:
            self._next_ckpt += cfg.checkpoint_interval
            self._checkpoint(collector)

    def _periodic_eval(self) -> tuple[dict, dict]:
        """Evaluate the deterministic actor; keep it as ``best_policy.pt`` if it is the best
        on the first scenario. (train.csv columns of that one, every scenario's summary)."""
        cfg, s = self.cfg, self.state
        t_eval = time.perf_counter()
        result = evaluate_actor(cfg, self.actor, cfg.eval.scenarios, cfg.eval.episodes)
        s.eval_time += time.perf_counter() - t_eval
        head = cfg.eval.scenarios[0]
        speed = result[head]["mean_approach_speed"]
        self._last_eval = f"{head} {speed:.1f} m/s"
        score = speed if result[head]["compliant"] else -math.inf
        if score > s.best:
            s.best = score
            self._save_policy(self.run_dir / "best_policy.pt", {"frames": s.frames, "eval": result})
        columns = {
            "eval_scenario": head,
            "eval_approach_speed": fmt(speed),
            "eval_compliant": int(result[head]["compliant"]),
        }
        return columns, result

    def _checkpoint(self, collector) -> None:
        s = self.state
        s.wall = time.perf_counter() - self._start
        state = {
            "config": self.config_yaml,
            **tree_to(self.algo.state_dict(), torch.device("cpu")),  # loads anywhere
            **asdict(s),
            "torch_rng": torch.get_rng_state(),
            "cuda_rng": self._cuda_rng_state(),
            "in_flight": in_flight.capture(collector),
        }
        ckpt.save_checkpoint(self.run_dir, s.frames, state, self.algo.dump_buffer)

    def _cuda_rng_state(self) -> torch.Tensor | None:
        """The exploration noise's generator on a GPU (None on the CPU)."""
        device = self.env.device
        return torch.cuda.get_rng_state(device) if device.type == "cuda" else None

    def _save_policy(self, path: Path, info: dict) -> None:
        weights = {k: v.cpu() for k, v in self.actor.state_dict().items()}  # loads anywhere
        ckpt.save_policy(path, actor_state=weights, config_yaml=self.config_yaml, info=info)


def train(cfg: TrainConfig, run_dir: Path) -> dict:
    """Train, checkpoint, evaluate; returns the final evaluation summary."""
    run_dir.mkdir(parents=True, exist_ok=True)
    Trainer(cfg, run_dir).run()
    return final_evaluation(cfg, run_dir)


def final_evaluation(cfg: TrainConfig, run_dir: Path) -> dict:
    """An ``rlctl eval`` of the best (else last) policy against the baselines, in run_dir/eval."""
    ecfg = eval_config_for(
        cfg, cfg.eval.final_scenarios, cfg.eval.final_controllers, cfg.eval.final_episodes, 2
    )
    ecfg = replace(ecfg, progress=cfg.progress, policy=str(run_dir))
    return run_eval(ecfg, run_dir / "eval")
