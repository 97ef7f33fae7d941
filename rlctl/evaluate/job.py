"""The ``rlctl eval`` job: config -> batched evaluation -> run directory."""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from rlctl.config import EvalConfig, to_eval_config
from rlctl.evaluate.report import summarize, write_metrics_csv, write_summary
from rlctl.evaluate.runner import PolicyFactory, evaluate
from rlctl.record.plots import approach_speed_boxplot


def run_eval(
    cfg: DictConfig | EvalConfig,
    run_dir: Path,
    policies: dict[str, PolicyFactory] | None = None,
) -> dict:
    """Validate, evaluate, write metrics/summary/plots/recording; return the summary."""
    eval_cfg = cfg if isinstance(cfg, EvalConfig) else to_eval_config(cfg)
    run_dir.mkdir(parents=True, exist_ok=True)
    if "rl" in eval_cfg.controllers and "rl" not in (policies or {}):
        from rlctl.controllers.rl import load_rl_controller

        path, limits = eval_cfg.policy, eval_cfg.env.limits()
        load_rl_controller(path, limits)  # fail before any work on a bad file
        policies = {**(policies or {}), "rl": lambda s, seed: load_rl_controller(path, limits)[0]}
    rows, recorded = evaluate(eval_cfg, policies)
    write_metrics_csv(run_dir / "metrics.csv", rows)
    summary = summarize(rows)
    table = write_summary(run_dir, summary)
    approach_speed_boxplot(run_dir / "approach_speed.png", rows)
    if eval_cfg.record.episodes > 0:
        from rlctl.record.rerun_log import write_eval_recording

        yaml = OmegaConf.to_yaml(OmegaConf.structured(eval_cfg))
        write_eval_recording(
            run_dir / "eval.rrd",
            recorded,
            run_id=f"eval/{run_dir.resolve()}",
            properties={"config": yaml, "seed": str(eval_cfg.seed)},
            dt=eval_cfg.env.dt,
            zigzag_threshold_deg=eval_cfg.zigzag_threshold,
        )
    print(table)
    print(f"run directory: {run_dir}")
    return summary
