"""``rlctl <command> [hydra overrides]``: every command is a Hydra app over ``rlctl/conf``."""

from __future__ import annotations

import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from rlctl.config import register_schemas

register_schemas()


@hydra.main(version_base=None, config_path="conf", config_name="eval")
def eval_app(cfg: DictConfig) -> float:
    from rlctl.evaluate.job import run_eval

    summary = run_eval(cfg, Path(HydraConfig.get().runtime.output_dir))
    speeds = [s["mean_approach_speed"] for by_c in summary.values() for s in by_c.values()]
    return sum(speeds) / len(speeds)


@hydra.main(version_base=None, config_path="conf", config_name="train")
def train_app(cfg: DictConfig) -> float:
    """Returns the final spawn-ahead approach speed of ``rl`` (the Optuna objective).

    In a multirun a failing job is recorded (``FAILED`` in its run directory) and returns
    NaN, so the other jobs run and keep their results; a single run fails normally.
    """
    from hydra.types import RunMode
    from omegaconf import OmegaConf

    from rlctl.sweep import record_failure
    from rlctl.train.loop import train
    from rlctl.train.schema import validate_train

    run_dir = Path(HydraConfig.get().runtime.output_dir)
    try:
        train_cfg = OmegaConf.to_object(cfg)
        validate_train(train_cfg)
        summary = train(train_cfg, run_dir)
    except Exception as err:
        if HydraConfig.get().mode != RunMode.MULTIRUN:
            raise
        record_failure(run_dir, err)
        print(f"job {HydraConfig.get().job.num} failed: {err}", file=sys.stderr)
        return float("nan")
    return summary.get("spawn_ahead", {}).get("rl", {}).get("mean_approach_speed", float("nan"))


def _analysis_app(config_name: str, job: str):
    @hydra.main(version_base=None, config_path="conf", config_name=config_name)
    def app(cfg: DictConfig) -> None:
        from omegaconf import OmegaConf

        from rlctl.analysis import job as jobs

        getattr(jobs, job)(OmegaConf.to_object(cfg), Path(HydraConfig.get().runtime.output_dir))

    return app


@hydra.main(version_base=None, config_path="conf", config_name="reproduce")
def reproduce_app(cfg: DictConfig) -> None:
    from omegaconf import OmegaConf

    from rlctl.reproduce import run_reproduce

    run_reproduce(OmegaConf.to_object(cfg), Path(HydraConfig.get().runtime.output_dir))


COMMANDS = {
    "eval": eval_app,
    "train": train_app,
    "analyze": _analysis_app("analyze", "run_analyze"),
    "discretize": _analysis_app("discretize", "run_discretize"),
    "export-c": _analysis_app("export_c", "run_export_c"),
    "reproduce": reproduce_app,
}
USAGE = (
    f"usage: rlctl {{{','.join(COMMANDS)}}} [hydra overrides]  (rlctl eval --help)\n"
    "       rlctl compare SWEEP_DIR [RUN_DIR ...] | rlctl view RUN_DIR [--web]"
)


PLAIN_COMMANDS = {"compare": "rlctl.compare.job", "view": "rlctl.view"}
"""Commands over existing run directories: argparse, not Hydra (they compose no config)."""


def main() -> None:
    if len(sys.argv) >= 2 and sys.argv[1] in PLAIN_COMMANDS:
        import importlib

        importlib.import_module(PLAIN_COMMANDS[sys.argv[1]]).main(sys.argv[2:])
        return
    if len(sys.argv) < 2 or sys.argv[1] not in COMMANDS:
        print(USAGE, file=sys.stderr)
        raise SystemExit(2)
    command = sys.argv.pop(1)
    if command == "reproduce" and "--quick" in sys.argv:  # the documented short form
        sys.argv[sys.argv.index("--quick")] = "quick=true"
    sys.argv[0] = f"rlctl {command}"
    COMMANDS[command]()


if __name__ == "__main__":
    main()
