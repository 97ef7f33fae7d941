"""Each safeguard rule off in turn, for a policy trained with the safeguards on its path.

    python experiments/ablation.py experiments/policies/sac_heading_safeguards.pt \\
        > experiments/results/ablation.md

The network is the same in every column; only its action path changes, so each column
shows what that rule contributes (and whether the guarantee survives without it).
"""

from __future__ import annotations

import functools
import sys
from dataclasses import replace

from hydra import compose, initialize_config_module
from omegaconf import OmegaConf

from rlctl.evaluate.report import summarize
from rlctl.evaluate.runner import evaluate
from rlctl.policies.learned import load_actor, rl_controller
from rlctl.schema.eval import EvalConfig
from rlctl.schema.store import register_schemas

SCENARIOS = ["train", "catch_up", "spawn_ahead", "close_up", "full_trajectory", "turning"]
VARIANTS = {
    "all rules": {},
    **{f"{r} off": {r: False} for r in ("direction", "speed", "convergence")},
}


def _cell(s: dict) -> str:
    speed = f"{s['mean_approach_speed']:.1f}"
    speed = speed if s["compliant"] else f"× {speed} ({s['violating_episodes']} ep.)"
    worst = s["worst_time_to_join"]
    joined = f"{worst:.0f} s" if worst is not None else f"— ({s['success_rate']:.0%} joined)"
    return f"{speed} / {joined} / {100 * s['mean_own_share']:.0f} %"


def main(policy: str, episodes: int = 300) -> str:
    actor, train_cfg = load_actor(policy)
    cfg = EvalConfig(
        scenarios=SCENARIOS, controllers=["rl"], policy=policy, episodes=episodes, progress=False
    )
    cfg = replace(cfg, record=replace(cfg.record, episodes=0), scenario=_library())
    results = {}
    for name, off in VARIANTS.items():
        trained = replace(train_cfg, safeguards=replace(train_cfg.safeguards, **off))
        factory = functools.partial(_controller, actor, trained, cfg.env.limits())
        rows, _ = evaluate(cfg, overrides={"rl": factory})
        results[name] = summarize(rows)
    out = [
        f"Safeguard ablation of `{policy}`, {episodes} episodes per cell, seed 0: mean "
        "approach speed (m/s) / worst-case time to join / the network's own heading flown "
        "(% of steps). × = broke the direction constraint (episodes), — = not all joined.\n",
        "| scenario | " + " | ".join(VARIANTS) + " |",
        "|---" * (len(VARIANTS) + 1) + "|",
    ]
    for sc in SCENARIOS:
        out.append(f"| {sc} | " + " | ".join(_cell(results[v][sc]["rl"]) for v in VARIANTS) + " |")
    return "\n".join(out) + "\n"


def _controller(actor, trained, limits, scenario, seed):
    """The evaluator's ``(scenario, seed) -> policy`` for one action path of the network."""
    return rl_controller(actor, trained, limits)


def _library():
    """The scenario library as ``rlctl eval`` composes it."""
    register_schemas()
    with initialize_config_module("rlctl.conf", version_base=None):
        return OmegaConf.to_object(compose("eval")).scenario


if __name__ == "__main__":
    print(main(sys.argv[1], *(int(a) for a in sys.argv[2:])), end="")
