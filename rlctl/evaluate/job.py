"""The ``rlctl eval`` job: config -> batched evaluation -> run directory."""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from rlctl.config import EvalConfig, to_eval_config
from rlctl.evaluate.report import summarize, write_metrics_csv, write_summary
from rlctl.evaluate.runner import PolicyFactory, evaluate
from rlctl.record.plots import approach_speed_boxplot


def learned_policies(cfg: EvalConfig) -> dict[str, PolicyFactory]:
    """Factories of ``rl``/``grid`` (``+safeguards``) controllers named in ``cfg.controllers``.

    Files are loaded and checked here, before any work; a grid must come from a policy of
    the same variant as ``policy=`` when both are given.
    """
    from rlctl.analysis.discrete import load_grid
    from rlctl.controllers.rl import load_rl_controller

    limits, factories = cfg.env.limits(), {}
    wanted = {c for c in cfg.controllers if c.partition("+")[0] in ("rl", "grid", "supervised")}
    variant = None
    if cfg.policy is not None and any(c.startswith("rl") for c in wanted):
        _, train_cfg = load_rl_controller(cfg.policy, limits)
        variant = train_cfg.variant.name
    grid = None
    if cfg.grid is not None and any(c.startswith(("grid", "supervised")) for c in wanted):
        grid = load_grid(cfg.grid, expect_variant=variant)
        grid_cfg = grid.train_config()
    for name in wanted:
        forced = name.endswith("+safeguards") or None
        if name == "supervised":
            from rlctl.controllers.supervisor import supervised_controller

            factories[name] = lambda s, seed: supervised_controller(
                cfg.supervisor, grid, limits, cfg.control, cfg.safeguards
            )
        elif name.startswith("rl"):
            factories[name] = lambda s, seed, f=forced: load_rl_controller(cfg.policy, limits, f)[0]
        else:
            factories[name] = lambda s, seed, f=bool(forced): grid.controller(
                limits, grid_cfg.control, grid_cfg.safeguards, force_safeguards=f
            )
    return factories


def reference_policies(cfg: EvalConfig) -> dict[str, PolicyFactory]:
    """``optimal``: the sampling-MPC reference, told each scenario's end distance."""
    if "optimal" not in cfg.controllers:
        return {}
    from tensordict.nn import TensorDictModule

    from rlctl.controllers.baselines import CONTROLLER_KEYS
    from rlctl.controllers.optimal import Optimal

    limits = cfg.env.limits()

    def factory(scenario: str, seed: int):
        end = cfg.scenario[scenario].end_distance
        module = Optimal(limits, cfg.control, end, spec=cfg.optimal, seed=seed)
        return TensorDictModule(module, in_keys=CONTROLLER_KEYS, out_keys=["action"])

    return {"optimal": factory}


def run_eval(
    cfg: DictConfig | EvalConfig,
    run_dir: Path,
    policies: dict[str, PolicyFactory] | None = None,
) -> dict:
    """Validate, evaluate, write metrics/summary/plots/recording; return the summary."""
    eval_cfg = cfg if isinstance(cfg, EvalConfig) else to_eval_config(cfg)
    run_dir.mkdir(parents=True, exist_ok=True)
    policies = {**learned_policies(eval_cfg), **reference_policies(eval_cfg), **(policies or {})}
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
            supervisor=eval_cfg.supervisor if "supervised" in eval_cfg.controllers else None,
        )
    if "supervised" in eval_cfg.controllers:
        from rlctl.record.plots import allocation_map

        allocation_map(run_dir / "allocation_map.png", eval_cfg.supervisor)
    print(table)
    print(f"run directory: {run_dir}")
    return summary
