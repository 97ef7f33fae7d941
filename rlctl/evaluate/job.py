"""The ``rlctl eval`` job: config -> batched evaluation -> run directory."""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from rlctl.controllers.supervisor import zone_outlines
from rlctl.evaluate.report import summarize, write_metrics_csv, write_summary
from rlctl.evaluate.runner import PolicyFactory, evaluate
from rlctl.output.console import say
from rlctl.policies.learned import load_actor
from rlctl.policies.registry import (
    REFERENCE,
    check_controller_names,
    check_reference_members,
    uses_policy,
)
from rlctl.record.eval_recording import write_eval_recording
from rlctl.record.plots import allocation_map, approach_speed_boxplot
from rlctl.record.video import write_episode_videos
from rlctl.schema.eval import EvalConfig, validate_eval


def check_eval(cfg: EvalConfig) -> EvalConfig:
    """Every value and every controller name of ``cfg``, before any work."""
    validate_eval(cfg)
    check_controller_names(cfg.controllers, cfg.policy, cfg.grid)
    if REFERENCE in cfg.controllers:
        check_reference_members(cfg.reference_members)
    return cfg


def to_eval_config(cfg: DictConfig) -> EvalConfig:
    """Hydra's DictConfig -> a checked ``EvalConfig`` object."""
    return check_eval(OmegaConf.to_object(cfg))


def run_eval(
    cfg: DictConfig | EvalConfig,
    run_dir: Path,
    overrides: dict[str, PolicyFactory] | None = None,
) -> dict:
    """Validate, evaluate, write metrics/summary/plots/recording; return the summary."""
    eval_cfg = check_eval(cfg) if isinstance(cfg, EvalConfig) else to_eval_config(cfg)
    run_dir.mkdir(parents=True, exist_ok=True)
    rows, recorded = evaluate(eval_cfg, overrides)
    write_metrics_csv(run_dir / "metrics.csv", rows)
    summary = summarize(rows)
    table = write_summary(run_dir, summary)
    approach_speed_boxplot(run_dir / "approach_speed.png", rows)
    supervised = "supervised" in eval_cfg.controllers
    zones = zone_outlines(eval_cfg.supervisor) if supervised else None
    if eval_cfg.record.episodes > 0:
        write_eval_recording(
            run_dir / "eval.rrd",
            recorded,
            run_id=f"eval/{run_dir.resolve()}",
            properties={
                "config": OmegaConf.to_yaml(OmegaConf.structured(eval_cfg)),
                "seed": str(eval_cfg.seed),
            },
            dt=eval_cfg.env.dt,
            zones=zones,
        )
    if eval_cfg.record.episodes > 0 and eval_cfg.record.video:
        videos = write_episode_videos(run_dir / "videos", recorded, eval_cfg.env.dt)
        say(f"videos: {len(videos)} GIFs in {run_dir / 'videos'}")
    if zones is not None:
        allocation_map(run_dir / "allocation_map.png", zones, eval_cfg.supervisor.name)
    say(table)
    for scenario, by_controller in summary.items():
        stats = next(iter(by_controller.values()))
        if stats["unjoinable_episodes"]:  # the same episodes for every controller
            limit = eval_cfg.scenario[scenario].max_steps or eval_cfg.env.max_steps
            say(
                f"warning: {scenario}: {stats['unjoinable_episodes']} of {stats['episodes']} "
                f"episodes cannot be joined within the time limit ({limit} steps of "
                f"{eval_cfg.env.dt:g} s) by any compliant controller (certified lower bound)"
            )
    if uses_policy(eval_cfg.controllers):
        _, train_cfg = load_actor(eval_cfg.policy)
        say(
            f"rl = {eval_cfg.policy}: {train_cfg.variant.name} {train_cfg.algo.name.upper()}, "
            f"seed {train_cfg.seed}, {train_cfg.collector.total_frames} frames"
        )
    say(f"run directory: {run_dir}")
    return summary
