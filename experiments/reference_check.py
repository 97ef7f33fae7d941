"""Is the reference really the best we know? Its members, planted strategies that are not
members, and the certified lower bound, on every scenario, over the same episodes.

    python experiments/reference_check.py [--episodes 200]   # -> experiments/results/reference.md

Per scenario: each controller's mean approach speed, violating episodes, joined share and
lower bound / time to join; the reference's "flown by"; and per planted strategy, in how
many episodes it joined sooner than the reference, and by how much at most.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rlctl.evaluate.report import summarize  # noqa: E402
from rlctl.evaluate.runner import evaluate  # noqa: E402
from rlctl.output.atomic import atomic_write_text  # noqa: E402
from tests.conftest import eval_config  # noqa: E402
from tests.planted import PLANTED, planted_policy  # noqa: E402

SCENARIOS = ["catch_up", "close_up", "spawn_ahead", "full_trajectory", "turning", "train"]


def _time(row) -> float:
    return row["time_to_join"] if row["success"] and row["compliant"] else math.inf


def scenario_lines(scenario: str, episodes: int) -> list[str]:
    cfg = eval_config(f"scenarios=[{scenario}]", "controllers=[reference]", f"episodes={episodes}")
    cfg.record.episodes = 0
    cfg.controllers = ["reference", *cfg.reference_members, *PLANTED]
    lim, end = cfg.env.limits(), cfg.scenario[scenario].end_distance
    overrides = {
        name: (lambda s, seed, name=name: planted_policy(name, lim, cfg.control, end))
        for name in PLANTED
    }
    start = time.perf_counter()
    rows, _ = evaluate(cfg, overrides)
    wall = time.perf_counter() - start
    summary = summarize(rows)[scenario]
    by: dict[str, list[dict]] = {}
    for r in rows:
        by.setdefault(r["controller"], []).append(r)
    ref = by["reference"]
    lines = [
        f"### {scenario} ({episodes} episodes, {wall:.0f} s)",
        "",
        "| controller | role | mean approach speed (m/s) | violating | joined | lower bound / time "
        "| joined sooner than the reference | by at most |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name in cfg.controllers:
        s = summary[name]
        role = "reference" if name == "reference" else "member"
        role = "planted" if name in PLANTED else role
        sooner, most = "", ""
        if name != "reference":
            pairs = [(_time(p), _time(r)) for p, r in zip(by[name], ref, strict=True)]
            wins = [r / p for p, r in pairs if p < r]
            sooner = f"{len(wins)}"
            most = f"{100 * (max(wins) - 1):.1f} %" if wins else "—"
            most = "reference did not join" if most == "inf %" else most
        share = s["mean_bound_share"]
        lines.append(
            f"| {name} | {role} | {s['mean_approach_speed']:.1f} | {s['violating_episodes']} | "
            f"{100 * s['success_rate']:.1f} % | {'—' if share is None else f'{share:.3f}'} | "
            f"{sooner} | {most} |"
        )
    flown = summary["reference"]["flown_by"] or {"reference": 1.0}
    lines += [
        "",
        "Reference flown by: " + ", ".join(f"{n} {100 * k:.0f} %" for n, k in flown.items()),
        "",
    ]
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--out", default=str(ROOT / "experiments/results/reference.md"))
    args = parser.parse_args()
    lines = [
        "# The reference against its members, planted strategies and the lower bound",
        "",
        f"`python experiments/reference_check.py --episodes {args.episodes}` (seed 0, default "
        "physics; 2 cores). A member's or planted strategy's episode counts as joined sooner "
        "only if it joined without breaking the direction constraint. A planted strategy that "
        "joins sooner in some episode shows the reference is the best known, not the optimum; "
        "the lower bound / time column is the certified side (1.000 = at the physical limit).",
        "",
    ]
    for scenario in SCENARIOS:
        lines += scenario_lines(scenario, args.episodes)
        print("\n".join(lines[-12:]), flush=True)
    atomic_write_text(Path(args.out), "\n".join(lines) + "\n")
    print(f"written: {args.out}")


if __name__ == "__main__":
    main()
