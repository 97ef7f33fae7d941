"""What each scenario asks: distance at spawn, swarm turns seen, set-point speed range.

    python experiments/scenario_stats.py RUN_DIR > experiments/results/scenarios.md

``RUN_DIR`` is an ``rlctl eval`` run (its metrics.csv and .hydra/config.yaml). Turns seen
depend on how fast the controller joins, so they are given per controller; the set-point
speed range is analytic (``rlctl.sim.physics.set_point_speeds``) over the scenario's
tightest turn and the slight curve of its straights.
"""

from __future__ import annotations

import sys
from collections import defaultdict
from pathlib import Path

import torch
from omegaconf import OmegaConf

from rlctl.evaluate.report import read_metrics_csv
from rlctl.schema.eval import EvalConfig
from rlctl.sim.physics import set_point_speeds


def _config(run_dir: Path) -> EvalConfig:
    """The run's eval config, typed (its saved YAML merged onto the schema)."""
    saved = OmegaConf.load(run_dir / ".hydra/config.yaml")
    return OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(EvalConfig), saved))


def _speed_range(cfg, name: str) -> str:
    sc, vs = cfg.scenario[name], cfg.env.swarm_speed
    radii = [sc.swarm.curve_radius_min]
    if sc.swarm.turns[1] > 0:
        radii.append(sc.swarm.turn_radius[0])
    lo = min(set_point_speeds(vs, r, sc.offset_max)[0] for r in radii)
    hi = max(set_point_speeds(vs, r, sc.offset_max)[1] for r in radii)
    return f"{lo:.0f}–{hi:.0f}"


def main(run_dir: Path) -> str:
    cfg = _config(run_dir)
    groups: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for row in read_metrics_csv(run_dir / "metrics.csv"):
        groups[(row["scenario"], row["controller"])].append(row)
    out = [
        f"Scenario statistics of `{run_dir}` ({cfg.episodes} episodes, seed {cfg.seed}).\n",
        "| scenario | controller | start distance min / median / max (km) "
        "| turns seen: mean, ≥ 1, ≥ 2 | set-point speed (m/s) | lower bound median (s) |",
        "|---|---|---|---|---|---|",
    ]
    for (scenario, controller), rows in groups.items():
        d = torch.tensor([float(r["start_distance"]) for r in rows]) / 1000
        turns = torch.tensor([float(r["turns_seen"]) for r in rows])
        bound = torch.tensor([float(r["time_bound"]) for r in rows])
        out.append(
            f"| {scenario} | {controller} | {d.min():.2f} / {d.median():.1f} / {d.max():.1f} "
            f"| {turns.mean():.1f}, {(turns >= 1).float().mean():.0%}, "
            f"{(turns >= 2).float().mean():.0%} | {_speed_range(cfg, scenario)} "
            f"| {bound.median():.0f} |"
        )
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    print(main(Path(sys.argv[1])), end="")
