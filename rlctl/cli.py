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
    from omegaconf import OmegaConf

    from rlctl.train.loop import train
    from rlctl.train.schema import validate_train

    train_cfg = OmegaConf.to_object(cfg)
    validate_train(train_cfg)
    summary = train(train_cfg, Path(HydraConfig.get().runtime.output_dir))
    return summary.get("spawn_ahead", {}).get("rl", {}).get("mean_approach_speed", float("nan"))


def _analysis_app(config_name: str, job: str):
    @hydra.main(version_base=None, config_path="conf", config_name=config_name)
    def app(cfg: DictConfig) -> None:
        from omegaconf import OmegaConf

        from rlctl.analysis import job as jobs

        getattr(jobs, job)(OmegaConf.to_object(cfg), Path(HydraConfig.get().runtime.output_dir))

    return app


COMMANDS = {
    "eval": eval_app,
    "train": train_app,
    "analyze": _analysis_app("analyze", "run_analyze"),
    "discretize": _analysis_app("discretize", "run_discretize"),
    "export-c": _analysis_app("export_c", "run_export_c"),
}
EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"


def _search_path_override() -> list[str]:
    """Let Hydra find ``experiments/experiment/*.yaml`` (repo checkout or the current dir)."""
    dirs = [p for p in (Path.cwd() / "experiments", EXPERIMENTS) if p.is_dir()]
    if not dirs or any(a.startswith("hydra.searchpath") for a in sys.argv):
        return []
    unique = list(dict.fromkeys(str(p) for p in dirs))
    return ["hydra.searchpath=[" + ",".join(f"file://{p}" for p in unique) + "]"]


USAGE = f"usage: rlctl {{{','.join(COMMANDS)}}} [hydra overrides]  (rlctl eval --help)"


def main() -> None:
    if len(sys.argv) < 2 or sys.argv[1] not in COMMANDS:
        print(USAGE, file=sys.stderr)
        raise SystemExit(2)
    command = sys.argv.pop(1)
    sys.argv[0] = f"rlctl {command}"
    sys.argv[1:1] = _search_path_override()
    COMMANDS[command]()


if __name__ == "__main__":
    main()
