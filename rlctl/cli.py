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


COMMANDS = {"eval": eval_app}
USAGE = f"usage: rlctl {{{','.join(COMMANDS)}}} [hydra overrides]  (rlctl eval --help)"


def main() -> None:
    if len(sys.argv) < 2 or sys.argv[1] not in COMMANDS:
        print(USAGE, file=sys.stderr)
        raise SystemExit(2)
    command = sys.argv.pop(1)
    sys.argv[0] = f"rlctl {command}"
    COMMANDS[command]()


if __name__ == "__main__":
    main()
