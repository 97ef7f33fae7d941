"""Env-steps/s of the batched TorchRL env (eager and compiled step), beside the bare
physics kernel it wraps, the Gymnasium faces (single, eager and compiled, and vector) and
roll dynamics.

    .venv/bin/python experiments/benchmark_env.py [--quick]

Constant action, ``env.step`` loop, no resets (the time limit is lifted); each row is the
best of 5 timing windows. The bare kernel is ``rlctl.envs.formation.advance`` called on
the env's own state (physics, end tests and the relative geometry; no observation
transform, reward, action scaling or TorchRL step bookkeeping): the bound the env's
fixed per-step cost is measured against. Writes the table to
``experiments/results/benchmark_env.md``; ``--quick`` times briefly and only prints.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import gymnasium
import numpy as np
import torch

from rlctl.envs.build import make_env
from rlctl.envs.formation import advance
from rlctl.envs.gym_env import ENV_ID, load_scenario
from rlctl.schema.env import EnvSpec

RESULTS = Path(__file__).resolve().parent / "results" / "benchmark_env.md"
SIZES = (1, 1024, 8192, 65536)
ACTION = (0.0, 0.0)  # fly the swarm's heading at mid-range speed


def timed(step, seconds: float, repeats: int = 5) -> tuple[int, float]:
    """(calls, elapsed) of the fastest of ``repeats`` windows of ``seconds`` / ``repeats``.

    Best-of-windows, as ``timeit`` does: other processes on a shared machine only slow down.
    """
    windows = []
    for _ in range(repeats):
        calls, start = 0, time.perf_counter()
        while (elapsed := time.perf_counter() - start) < seconds / repeats:
            step()
            calls += 1
        windows.append((calls, elapsed))
    return min(windows, key=lambda w: w[1] / w[0])


def _env(n: int, compile: bool, roll_rate: float | None = None):
    scenario = dataclasses.replace(load_scenario("train"), max_steps=None)
    if roll_rate is not None:  # spawns inside what roll dynamics accept (docs/methods.md)
        scenario.rel_heading = [-80.0, 80.0]
    spec = EnvSpec(compile=compile, max_steps=10**9, roll_rate=roll_rate)
    return make_env(spec, scenario, num_envs=n)


def bench_torchrl(
    n: int, compile: bool, seconds: float, roll_rate: float | None = None
) -> tuple[int, float, float]:
    """(steps, elapsed, warm-up s) for ``n`` batched envs."""
    torch._dynamo.reset()  # compile for this N alone, as a run with one env size does
    env = _env(n, compile, roll_rate)
    action = torch.tensor(ACTION).expand(n, 2).clone()
    state = {"td": env.reset()}

    def step():
        state["td"]["action"] = action
        state["td"] = env.step(state["td"])["next"]

    start = time.perf_counter()
    for _ in range(3):  # the first call compiles, for this N
        step()
    warmup = time.perf_counter() - start
    return (*timed(step, seconds), warmup)


def bench_kernel(n: int, compile: bool, seconds: float) -> tuple[int, float, float]:
    """(steps, elapsed, warm-up s) of the bare physics step on ``n`` drones."""
    torch._dynamo.reset()
    base = _env(n, False).base_env
    base.reset()
    kernel = torch.compile(advance) if compile else advance
    ends = base.ends()
    lo, hi = base.action_spec.space.low, base.action_spec.space.high
    action = (lo + hi) / 2  # the physical command the scaled ACTION (0, 0) maps to
    plan = base._plan
    state = {"s": base._state}

    def step():
        state["s"], _ = kernel(state["s"], plan.seg_end, plan.seg_rate, action, base.limits, ends)

    start = time.perf_counter()
    for _ in range(3):
        step()
    warmup = time.perf_counter() - start
    return (*timed(step, seconds), warmup)


def bench_vector(n: int, seconds: float) -> tuple[int, float]:
    """(steps, elapsed) of ``gymnasium.make_vec`` with ``n`` envs, numpy in and out; its
    finished envs reset in the step (the torchrl rows never reset)."""
    env = gymnasium.make_vec(ENV_ID, num_envs=n)
    env.reset(seed=0)
    action = np.tile(np.array(ACTION, dtype=np.float32), (n, 1))

    def step():
        env.step(action)

    step()
    return timed(step, seconds)


def bench_gym(seconds: float, compile: bool) -> tuple[int, float, float]:
    """(steps, elapsed, cold start) of ``gymnasium.make``'s env: its fused step
    (``rlctl.envs.fused_step``), eager or compiled whole; the cold start is the
    construction, reset and first step (the compilation, or inductor's on-disk cache)."""
    start = time.perf_counter()
    env = gymnasium.make(ENV_ID, env={"compile": compile})
    env.reset(seed=0)
    action = np.array(ACTION, dtype=np.float32)

    def step():
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()

    step()
    cold = time.perf_counter() - start
    return (*timed(step, seconds), cold)


COLD_START = """
import time, numpy as np
start = time.perf_counter()
from rlctl.envs.gym_env import DroneFormationGymEnv
env = DroneFormationGymEnv(env={"compile": True})
env.reset(seed=0)
env.step(np.zeros(2, np.float32))
print(time.perf_counter() - start)
"""


def cold_start() -> float:
    """Seconds from import to the first step of the compiled Gymnasium face in a fresh
    process with an empty inductor cache: what a user's first run waits."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "TORCHINDUCTOR_CACHE_DIR": cache}
        ran = subprocess.run(
            [sys.executable, "-c", COLD_START], env=env, capture_output=True, text=True
        )
    if ran.returncode:
        raise RuntimeError(f"the cold-start process failed:\n{ran.stderr}")
    return float(ran.stdout.strip().splitlines()[-1])


def gym_rows(seconds: float) -> tuple[list, list[str]]:
    """The single Gymnasium face's rows, eager and compiled, and its start-up notes."""
    rows, notes = [], []
    for compile in (False, True):
        steps, elapsed, cold = bench_gym(seconds, compile)
        mode = "gymnasium.make, env.compile=true" if compile else "gymnasium (gymnasium.make)"
        rows.append((1, mode, steps / elapsed, 1e3 * elapsed / steps))
        if compile:
            notes.append(
                "gymnasium.make with env.compile=true, from construction to the first step: "
                f"{cold:.1f} s in this process (compiling, or reading inductor's on-disk "
                "cache); "
                f"{cold_start():.1f} s from import in a fresh process with an empty cache."
            )
    return rows, notes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="time briefly, do not write")
    args = parser.parse_args()
    seconds = 0.5 if args.quick else 5.0
    torch.set_num_threads(2)

    rows, warmups = [], []
    for compile in (False, True):
        name = "compiled" if compile else "eager"
        for n in SIZES:
            steps, elapsed, warmup = bench_torchrl(n, compile, seconds)
            rows.append((n, f"torchrl, {name} step", n * steps / elapsed, 1e3 * elapsed / steps))
            if compile:
                warmups.append(f"N={n}: {warmup:.1f} s")
            steps, elapsed, _ = bench_kernel(n, compile, seconds)
            rows.append((n, f"bare kernel, {name}", n * steps / elapsed, 1e3 * elapsed / steps))
    for n in SIZES[1:]:
        steps, elapsed = bench_vector(n, seconds)
        rows.append((n, "gymnasium.make_vec", n * steps / elapsed, 1e3 * elapsed / steps))
    gym, notes = gym_rows(seconds)
    rows += gym
    steps, elapsed, _ = bench_torchrl(8192, False, seconds, roll_rate=60.0)
    rows.append(
        (8192, "torchrl, eager, roll_rate=60", 8192 * steps / elapsed, 1e3 * elapsed / steps)
    )

    command = shlex.join([os.path.relpath(sys.executable), *sys.argv])
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    lines = [
        "| N | mode | env-steps/s | ms/step |",
        "|---:|:---|---:|---:|",
        *(f"| {n} | {mode} | {rate:,.0f} | {ms:.2f} |" for n, mode, rate, ms in rows),
        "",
        "torch.compile warm-up (first 3 steps: compilation, or inductor's on-disk cache when "
        f"warm): {'; '.join(warmups)}.",
        "",
        *notes,
        "",
        "The roll row spawns within ±80° (what roll dynamics accept), the others within ±90°.",
        "",
        f"Hardware: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
        f"torch {torch.__version__}, {torch.get_num_threads()} torch threads, "
        f"load average {load}.",
        f"Command: `{command}` (best of 5 windows, {seconds:g} s per row, after warm-up).",
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    if not args.quick:
        RESULTS.parent.mkdir(parents=True, exist_ok=True)
        tmp = RESULTS.with_suffix(".md.tmp")
        tmp.write_text("# Environment throughput\n\n" + text)
        os.replace(tmp, RESULTS)
        print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
