"""The MPC's coarse rollout model (``optimal.coarse_substeps``) against the exact one.

    python experiments/mpc_rollout_model.py [--episodes 200] [--seeds 0 1]
    # -> experiments/results/mpc_rollout_model.md

Two measurements, side by side in one run:

1. The model's error: random drone states and the MPC's own two-segment plans, flown for
   the horizon with the env's sub-steps and with ``coarse_substeps``, a swarm turning at a
   random rate up to turning's tightest (950 m); the step-end position gap, and how far
   the plans that part most turn (from the start heading or between their segments).
   Position only: the coarse model also checks the direction constraint only at step
   ends, which the evaluations below cover (their violating episodes).
2. What it changes: ``reference`` and ``optimal`` on every scenario (the MPC rides along
   in the reference), per seed, with the exact model and with the coarse one, the two
   alternated (which runs first swaps from seed to seed); each one's mean approach
   speed, violating and joined episodes, how many episodes the coarse model made slower or
   faster (approach speed) and joined at another step, and the wall time of each run.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rlctl.controllers.baselines import step_keys  # noqa: E402
from rlctl.controllers.optimal import Optimal  # noqa: E402
from rlctl.evaluate.runner import evaluate  # noqa: E402
from rlctl.output.atomic import atomic_write_text  # noqa: E402
from rlctl.output.provenance import code_label  # noqa: E402
from rlctl.schema.control import ControlSpec, OptimalSpec  # noqa: E402
from rlctl.sim.physics import FlightLimits, integrate  # noqa: E402
from rlctl.sim.scenario import ScenarioSpec  # noqa: E402
from tests.conftest import eval_config  # noqa: E402

SCENARIOS = ["catch_up", "close_up", "spawn_ahead", "full_trajectory", "turning"]
SCENARIOS += ["out_of_domain", "train"]
CONTROLLERS = ["reference", "optimal"]


def model_error(plans: int = 4000, seed: int = 0) -> tuple[dict[int, torch.Tensor], torch.Tensor]:
    """Step -> the step-end position gaps (m) between the coarse and the exact model; and
    per plan, its largest heading change (deg): start to first segment, or between them."""
    lim, spec = FlightLimits(), OptimalSpec()
    gen = torch.Generator().manual_seed(seed)
    n = plans // spec.candidates
    mpc = Optimal(lim, ControlSpec(), ScenarioSpec(), spec)
    headings, speeds = mpc._plans(step_keys(seed, torch.arange(n), torch.zeros(n, 1).long()))
    k = spec.candidates
    psi = ((torch.rand(n, 1, generator=gen) - 0.5) * math.pi).expand(n, k)
    v = (lim.v_min + (lim.v_max - lim.v_min) * torch.rand(n, 1, generator=gen)).expand(n, k)
    rate = (2 * torch.rand(n, 1, generator=gen) - 1) * lim.swarm_speed / 950.0  # turning's
    coarse = OptimalSpec().coarse_substeps
    models = {s: FlightLimits(substeps=s) for s in (lim.substeps, coarse)}
    states = {s: (torch.zeros(n, k), torch.zeros(n, k), psi, v) for s in models}
    gaps = {}
    for t in range(spec.horizon):
        swarm = rate * (t * lim.dt)
        for s, model in models.items():
            flown = integrate(*states[s], swarm, rate, headings[..., t], speeds[..., t], model)
            states[s] = flown[:4]
        (xe, ye, *_), (xc, yc, *_) = states[lim.substeps], states[coarse]
        gaps[t + 1] = torch.hypot(xe - xc, ye - yc).flatten()
    first, last = headings[..., 0], headings[..., -1]
    turn = torch.maximum((first - psi).abs(), (last - first).abs())
    return gaps, torch.rad2deg(turn).flatten()


def evaluations(episodes: int, seed: int, exact_first: bool) -> tuple[dict, dict]:
    """Substeps -> (rows by (scenario, controller), wall seconds)."""
    rows, walls = {}, {}
    order = (FlightLimits().substeps, OptimalSpec().coarse_substeps)
    for substeps in order if exact_first else order[::-1]:
        cfg = eval_config(
            f"scenarios=[{','.join(SCENARIOS)}]",
            f"controllers=[{','.join(CONTROLLERS)}]",
            f"episodes={episodes}",
            f"seed={seed}",
            f"optimal.coarse_substeps={substeps}",
            "workers=0",
        )
        cfg.record.episodes = 0
        start = time.perf_counter()
        flown, _ = evaluate(cfg)
        walls[substeps] = time.perf_counter() - start
        by: dict = {}
        for r in flown:
            by.setdefault((r["scenario"], r["controller"]), []).append(r)
        rows[substeps] = by
    return rows, walls


def _mean(rows: list[dict]) -> float:
    return sum(r["approach_speed"] for r in rows) / len(rows)


def comparison_lines(rows: dict, walls: dict, seed: int, episodes: int) -> list[str]:
    exact, coarse = FlightLimits().substeps, OptimalSpec().coarse_substeps
    lines = [
        f"### seed {seed} ({episodes} episodes per scenario)",
        "",
        f"Wall time of the whole evaluation: {walls[exact]:.0f} s exact, "
        f"{walls[coarse]:.0f} s coarse ({walls[coarse] / walls[exact]:.2f}).",
        "",
        "| scenario | controller | exact (m/s) | coarse (m/s) | violating exact / coarse "
        "| joined exact / coarse | episodes slower / faster with the coarse model "
        "| joined at another step: episodes, largest change (s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for scenario in SCENARIOS:
        for controller in CONTROLLERS:
            a, b = rows[exact][(scenario, controller)], rows[coarse][(scenario, controller)]
            pairs = [(x["approach_speed"], y["approach_speed"]) for x, y in zip(a, b, strict=True)]
            slower, faster = sum(y < x for x, y in pairs), sum(y > x for x, y in pairs)
            both = [(x, y) for x, y in zip(a, b, strict=True) if x["success"] and y["success"]]
            moved = [abs(y["time_to_join"] - x["time_to_join"]) for x, y in both]
            moved = [d for d in moved if d > 0]
            bad = [sum(not r["compliant"] for r in side) for side in (a, b)]
            joined = [sum(bool(r["success"]) for r in side) for side in (a, b)]
            lines.append(
                f"| {scenario} | {controller} | {_mean(a):.2f} | {_mean(b):.2f} "
                f"| {bad[0]} / {bad[1]} | {joined[0]} / {joined[1]} | {slower} / {faster} "
                f"| {len(moved)}, {max(moved, default=0):.0f} |"
            )
    return lines + [""]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--out", default=str(ROOT / "experiments/results/mpc_rollout_model.md"))
    args = parser.parse_args()
    torch.set_num_threads(1)
    commit = code_label()
    lines = [
        "# The MPC's coarse rollout model against the exact one",
        "",
        f"`python experiments/mpc_rollout_model.py --episodes {args.episodes} --seeds "
        f"{' '.join(map(str, args.seeds))}` at {commit} ({len(os.sched_getaffinity(0))} "
        "cores; `rlctl eval`'s default workers). "
        "Exact: the env's 5 sub-steps per control step (`optimal.coarse_substeps=5`); "
        "coarse: 1, the default, used where the join distance is at least v_max · dt (every "
        "scenario here but close_up, which keeps the exact model: its rows are equal).",
        "",
        "## The model's step-end position error (4000 random plans, turn rates up to "
        "turning's tightest)",
        "",
        "| step | median (m) | 99th percentile (m) | max (m) |",
        "|---|---|---|---|",
    ]
    gaps, turn = model_error()
    for step, gap in gaps.items():
        if step in (1, 2, 5, 10, 15):
            q = torch.quantile(gap, torch.tensor([0.5, 0.99])).tolist()
            lines.append(f"| {step} | {q[0]:.1f} | {q[1]:.1f} | {gap.max():.1f} |")
    end = gaps[max(gaps)]
    for beyond in (100.0, 200.0):
        far = end > beyond
        lines += [
            "",
            f"Beyond {beyond:.0f} m after the last step: {int(far.sum())} plans "
            f"({100 * float(far.float().mean()):.1f} %); their largest heading change "
            f"{float(turn[far].min()):.0f}–{float(turn[far].max()):.0f} deg "
            f"(all plans: median {float(turn.median()):.0f} deg).",
        ]
    lines += ["", "## What it changes", ""]
    for i, seed in enumerate(args.seeds):
        rows, walls = evaluations(args.episodes, seed, exact_first=i % 2 == 0)
        lines += comparison_lines(rows, walls, seed, args.episodes)
        print(f"seed {seed}: {walls}", flush=True)
    atomic_write_text(Path(args.out), "\n".join(lines))
    print(f"written: {args.out}")


if __name__ == "__main__":
    main()
