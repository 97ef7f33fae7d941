"""Scale-out on one machine, measured side by side in one run: collection frames/s of the
in-process collector, K collector processes and K Ray actors (a local ``ray start --head``
cluster), and the wall time of the same 2-job sweep through joblib and the Ray launcher.

    .venv/bin/python experiments/benchmark_scale_out.py     # about 4 minutes on 2 cores

Writes ``experiments/results/benchmark_scale_out.md``. On a 2-core machine no backend can
gain: what this measures is each backend's overhead, the number a bigger machine divides.
The cluster declares 4 logical CPUs so that 4 actors of 1 CPU each can be placed (as 4
processes share the 2 cores).
"""

from __future__ import annotations

import os
import platform
import secrets
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "experiments"))
sys.path.insert(0, str(ROOT))
from benchmark_train import collect_rate, train_config  # noqa: E402 - a sibling script

from rlctl.policies.networks import make_actor  # noqa: E402
from tests.conftest import TINY_TRAIN  # noqa: E402 - the tests' tiny training budget

RESULTS = ROOT / "experiments" / "results" / "benchmark_scale_out.md"
BIN = Path(sys.executable).parent
NUM_ENVS = 64
FRAMES_PER_BATCH = 4096


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_cluster(tmp: Path) -> tuple[str, dict]:
    (tmp / "token").write_text(secrets.token_hex(32))
    env = {**os.environ, "RAY_AUTH_TOKEN_PATH": str(tmp / "token")}
    port = _free_port()
    subprocess.run(
        [str(BIN / "ray"), "start", "--head", f"--port={port}", "--num-cpus=4"]
        + ["--include-dashboard=false", "--disable-usage-stats"],
        env=env,
        check=True,
        capture_output=True,
    )
    os.environ["RAY_AUTH_TOKEN_PATH"] = env["RAY_AUTH_TOKEN_PATH"]  # this process joins too
    return f"127.0.0.1:{port}", env


REPEATS = 3


def collection_rates(address: str) -> list[tuple[str, list[float]]]:
    """Frames/s after each collector's first batch (worker start-up excluded), ``REPEATS``
    times each, the collectors taking turns so that a slow spell hits them all alike."""
    base = train_config(
        f"collector.num_envs={NUM_ENVS}", f"collector.frames_per_batch={FRAMES_PER_BATCH}"
    )
    actor = make_actor(base)
    configs = [("in-process", base)]
    for backend, workers in (("local", 2), ("local", 4), ("ray", 1), ("ray", 2), ("ray", 4)):
        collector = replace(base.collector, workers=workers, backend=backend)
        collector.ray.address = address
        label = f"{'processes' if backend == 'local' else 'Ray actors'} x {workers}"
        configs.append((label, replace(base, collector=collector)))
    rates: dict[str, list[float]] = {label: [] for label, _ in configs}
    for _ in range(REPEATS):
        for label, cfg in configs:
            rates[label].append(collect_rate(cfg, actor))
    return list(rates.items())


def sweep_times(address: str, env: dict, tmp: Path) -> list[tuple[str, float]]:
    """Wall time of `rlctl train -m seed=0,1` (tiny budget) per launcher."""
    launchers = {
        "joblib (2 jobs in parallel)": ["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"],
        "Ray launcher (2 tasks, 1 CPU each)": [
            "hydra/launcher=ray",
            f"hydra.launcher.ray.init.address={address}",
            "hydra.launcher.ray.remote.num_cpus=1",
        ],
        "basic (one after the other)": [],
    }
    rows = []
    for name, launcher in launchers.items():
        sweep = tmp / name.split()[0]
        cmd = [str(BIN / "rlctl"), "train", "-m", *launcher, *TINY_TRAIN, "seed=0,1"]
        t0 = time.perf_counter()
        subprocess.run([*cmd, f"hydra.sweep.dir={sweep}"], env=env, check=True, capture_output=True)
        rows.append((name, time.perf_counter() - t0))
    return rows


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        address, env = start_cluster(Path(tmp))
        try:
            rates = collection_rates(address)
            sweeps = sweep_times(address, env, Path(tmp))
        finally:
            subprocess.run([str(BIN / "ray"), "stop", "--force"], env=env, capture_output=True)
    lines = [
        "# Scale-out on one machine: collectors and sweep launchers",
        "",
        "```bash",
        "python experiments/benchmark_scale_out.py",
        "```",
        "",
        f"{os.cpu_count()} CPU cores ({platform.processor() or platform.machine()}), "
        f"a local Ray cluster of 4 logical CPUs; collection: {NUM_ENVS} envs split over the "
        "workers, "
        f"{FRAMES_PER_BATCH} frames per batch, the heading-only SAC actor, frames/s after "
        "the first batch.",
        "",
        f"| collector | frames/s (median of {REPEATS}) | min - max | vs in-process |",
        "|---|---|---|---|",
    ]
    first = statistics.median(rates[0][1])
    for name, runs in rates:
        mid = statistics.median(runs)
        spread = f"{min(runs):,.0f} - {max(runs):,.0f}"
        lines.append(f"| {name} | {mid:,.0f} | {spread} | {mid / first:.2f} |")
    lines += [
        "",
        "Sweep of 2 tiny trainings (`tests/conftest.py` TINY_TRAIN, seeds 0 and 1), wall time "
        "including each job's start-up:",
        "",
        "| launcher | wall time (s) |",
        "|---|---|",
    ]
    lines += [f"| {name} | {seconds:.1f} |" for name, seconds in sweeps]
    RESULTS.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
