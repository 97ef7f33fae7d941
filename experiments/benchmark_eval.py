"""Benchmark of the main job's flights: pair by pair, side by side, and in worker processes.

    .venv/bin/python experiments/benchmark_eval.py   # -> experiments/results/benchmark_eval.md

The default ``rlctl eval`` (6 scenarios x its controllers x 500 episodes), three ways in one
run on this machine, each checked to give the same metric rows:
- pair by pair: one env batch per (scenario, controller), as ``rlctl eval`` flew before;
- side by side: a scenario's controllers in one env batch (``workers=1``);
- side by side in forked workers, one per core (``workers=0``, the default).
Only ``evaluate`` is timed: not the imports, not the files written.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import torch  # noqa: E402

from rlctl.evaluate.runner import eval_workers, evaluate  # noqa: E402
from rlctl.output.atomic import atomic_write_text  # noqa: E402
from tests.conftest import comparable_rows, eval_config  # noqa: E402


def pair_by_pair() -> list[dict]:
    cfg = eval_config()  # the test helper's default: workers=1
    rows = []
    for scenario in cfg.scenarios:
        for controller in cfg.controllers:
            one = eval_config(f"scenarios=[{scenario}]", f"controllers=[{controller}]", "workers=1")
            rows += evaluate(one)[0]
    return rows


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", default=str(ROOT / "experiments/results/benchmark_eval.md"))
    args = parser.parse_args()
    default = eval_config("workers=0")
    runs = {
        "pair by pair (one env batch per scenario x controller)": pair_by_pair,
        "side by side, `workers=1`": lambda: evaluate(eval_config("workers=1"))[0],
        f"side by side, `workers=0` ({eval_workers(default, {})} here)": lambda: evaluate(default)[
            0
        ],
    }
    seconds, results = {}, {}
    for name, run in runs.items():
        start = time.perf_counter()
        results[name] = comparable_rows(run())
        seconds[name] = time.perf_counter() - start
        print(f"{name}: {seconds[name]:.1f} s", flush=True)
    first = next(iter(results.values()))
    same = all(r == first for r in results.values())
    slowest = max(seconds.values())
    lines = [
        "# Main job flights benchmark",
        "",
        "Command: `.venv/bin/python experiments/benchmark_eval.py` "
        f"({platform.machine()}, {len(os.sched_getaffinity(0))} cores, "
        f"torch {torch.__version__}); `evaluate` on the defaults "
        f"({len(default.scenarios)} scenarios x {len(default.controllers)} controllers x "
        f"{default.episodes} episodes), timed alone (no imports, no files).",
        "",
        "| flights | evaluate (s) | speed-up |",
        "|---|---|---|",
        *(f"| {n} | {s:.1f} | {slowest / s:.2f}x |" for n, s in seconds.items()),
        "",
        f"Metric rows identical in all three: {'yes' if same else 'NO'} ({len(first)} rows).",
        "",
    ]
    atomic_write_text(Path(args.out), "\n".join(lines))
    print("\n".join(lines))
    if not same:
        raise SystemExit("the three ways gave different numbers")


if __name__ == "__main__":
    main()
