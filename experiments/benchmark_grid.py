"""Benchmark of the discretized policy: one decision, the C lookup, the analysis.

    .venv/bin/python experiments/benchmark_grid.py [--policy PATH] [--out FILE]

Measures, in one run on this machine: a single decision of the grid controller in plain
Python (``GridTable``) against a single forward of the trained MLP (the bare network and
the full TensorDict ``rl`` controller), the compiled C lookup of ``rlctl export-c``, and
the analysis of the default 41 x 41 x 72 grid (batched pass + consistency checks).
"""

from __future__ import annotations

import argparse
import platform
import random
import subprocess
import tempfile
import time
import timeit
from pathlib import Path

import torch
from tensordict import TensorDict
from torchrl.modules import MLP

from rlctl.analysis.consistency import analyze_controller, run_checks
from rlctl.analysis.discrete import discretize
from rlctl.analysis.export_c import c_header
from rlctl.policies.learned import DiscretePolicy, load_rl_controller
from rlctl.schema.analysis import ChecksSpec
from rlctl.schema.grid import GridSpec

ROOT = Path(__file__).resolve().parents[1]
C_MAIN = r"""
#include <stdio.h>
#include <time.h>
#include "grid.h"
#define N 4096
int main(void) {
    static double xs[N], ys[N], ts[N];
    unsigned s = 12345u;
    for (int n = 0; n < N; ++n) {
        s = s * 1103515245u + 12345u; xs[n] = ((s >> 8) % 80000) - 40000.0;
        s = s * 1103515245u + 12345u; ys[n] = ((s >> 8) % 80000) - 40000.0;
        s = s * 1103515245u + 12345u; ts[n] = ((s >> 8) % 6284) / 1000.0 - 3.142;
    }
    const long reps = 5000;
    float out[2]; double acc = 0.0;
    struct timespec a, b;
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (long r = 0; r < reps; ++r)
        for (int n = 0; n < N; ++n) { rlctl_grid_lookup(xs[n], ys[n], ts[n], out); acc += out[0]; }
    clock_gettime(CLOCK_MONOTONIC, &b);
    double ns = ((b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec)) / (double)(reps * N);
    printf("%.4f %g\n", ns, acc);
    return 0;
}
"""


def per_call_us(fn, number: int) -> float:
    return min(timeit.repeat(fn, number=number, repeat=5)) / number * 1e6


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument(
        "--policy", default=str(ROOT / "experiments/policies/sac_heading_safeguards.pt")
    )
    parser.add_argument("--out", default=str(ROOT / "experiments/results/benchmark_grid.md"))
    args = parser.parse_args()
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # one decision at a time: what a flight computer does
    spec = GridSpec()
    payload = discretize(Path(args.policy), spec)
    grid = DiscretePolicy(payload)
    table = grid.table()
    rng = random.Random(0)
    obs = [
        (rng.uniform(-4e4, 4e4), rng.uniform(-4e4, 4e4), rng.uniform(-3.14, 3.14))
        for _ in range(1000)
    ]
    it = iter(obs * 1000)
    lookup = table.lookup
    grid_us = per_call_us(lambda: lookup(*next(it)), 200_000)

    controller, train_cfg = load_rl_controller(args.policy, None)
    mlp = next(m for m in controller.modules() if isinstance(m, MLP))
    x = torch.zeros(1, mlp.in_features)
    with torch.no_grad():
        mlp_us = per_call_us(lambda: mlp(x), 5000)
    td = TensorDict(
        {
            "rel_pos": torch.tensor([[5000.0, 100.0]]),
            "rel_heading": torch.zeros(1),
            "speed": torch.full((1,), 140.0),
            "set_velocity": torch.tensor([[140.0, 0.0]]),
        },
        batch_size=[1],
    )
    rl_us = per_call_us(lambda: controller(td.clone()), 500)

    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "grid.h").write_text(c_header(grid))
        (Path(tmp) / "main.c").write_text(C_MAIN)
        subprocess.run(["cc", "-O2", "-o", f"{tmp}/bench", f"{tmp}/main.c", "-lm"], check=True)
        c_ns = float(
            subprocess.run(
                [f"{tmp}/bench"], capture_output=True, text=True, check=True
            ).stdout.split()[0]
        )

    torch.set_num_threads(threads)
    start = time.perf_counter()
    analysis = analyze_controller(controller, spec, train_cfg.env.limits())
    run_checks(analysis, ChecksSpec())
    analysis_s = time.perf_counter() - start

    policy = Path(args.policy).resolve()
    shown = policy.relative_to(ROOT) if policy.is_relative_to(ROOT) else policy
    lines = [
        "# Discretized policy benchmark",
        "",
        f"Command: `.venv/bin/python experiments/benchmark_grid.py` (policy `{shown}`), "
        f"{platform.machine()}, torch {torch.__version__}; decisions on 1 thread, the "
        f"analysis on {threads}.",
        "",
        "| what | time | goal |",
        "|---|---|---|",
        f"| one grid decision, Python (`GridTable`) | {grid_us:.2f} us | <= 2 us |",
        f"| one MLP forward (bare `MLP`, 1 x {mlp.in_features}) | {mlp_us:.1f} us | |",
        f"| grid speed-up vs the MLP forward | {mlp_us / grid_us:.0f}x | >= 15x |",
        f"| one decision of the full `rl` controller (TensorDict path) | {rl_us:.0f} us | |",
        f"| one C lookup (`export-c` header, cc -O2) | {c_ns:.1f} ns | <= 100 ns |",
        f"| analysis of the {'x'.join(map(str, spec.shape))} grid (pass + checks) | "
        f"{analysis_s:.2f} s | <= 5 s |",
        "",
    ]
    Path(args.out).write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
