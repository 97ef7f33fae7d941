"""Scale-out for real: Ray collectors and Hydra's Ray launcher on a Ray cluster started here
(`ray start --head`, 2 CPUs, on 127.0.0.1), and the Submitit launcher through its local
executor, the code path a SLURM job takes."""

import os
import secrets
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from rlctl.policies.files import read_policy

from .conftest import RLCTL
from .conftest import TINY_TRAIN as TINY

pytestmark = pytest.mark.slow  # a Ray cluster and a dozen tiny trainings: minutes
RAY = str(Path(sys.executable).with_name("ray"))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """(address, env) of a fresh local Ray head; Ray >= 2.5x requires an auth token."""
    root = tmp_path_factory.mktemp("ray")
    (root / "token").write_text(secrets.token_hex(32))
    env = {**os.environ, "RAY_AUTH_TOKEN_PATH": str(root / "token")}
    port = _free_port()
    head = [RAY, "start", "--head", f"--port={port}", "--num-cpus=2", "--block"]
    head += ["--include-dashboard=false", "--disable-usage-stats"]
    # --block keeps the head in this process group: ending the group stops this cluster
    # only, where `ray stop` would stop every Ray cluster of the user on the machine
    proc = subprocess.Popen(
        head, env=env, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    try:
        deadline = time.time() + 120
        while time.time() < deadline and proc.poll() is None:
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    break
            time.sleep(0.5)
        assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
        yield f"127.0.0.1:{port}", env
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def _rlctl(*args, env=None, check=True):
    run = subprocess.run([RLCTL, *args], capture_output=True, text=True, env=env, timeout=600)
    if check:
        assert run.returncode == 0, run.stderr[-3000:]
    return run


def _numbers(run_dir: Path) -> list[str]:
    """train.csv without its clock readings (wall_time, eval_time)."""
    return [r.rsplit(",", 2)[0] for r in (run_dir / "train.csv").read_text().splitlines()]


def test_ray_collectors_give_the_process_collectors_run(cluster, tmp_path):
    """Same seeds seed + k, same exploration noise, frames counted once: bit for bit."""
    address, env = cluster
    two = ["collector.workers=2", *TINY]
    _rlctl("train", *two, f"hydra.run.dir={tmp_path / 'procs'}")
    ray = [*two, "collector.backend=ray", f"collector.ray.address={address}"]
    _rlctl("train", *ray, f"hydra.run.dir={tmp_path / 'ray'}", env=env)
    assert _numbers(tmp_path / "ray") == _numbers(tmp_path / "procs")
    frames = [int(r.split(",")[0]) for r in _numbers(tmp_path / "ray")[1:]]
    assert frames == [256, 512, 768, 1024]


WORKERS = [*TINY, "collector.total_frames=1536", "collector.workers=2"]


@pytest.fixture(scope="module")
def never_stopped(tmp_path_factory):
    """Two process workers, 1536 frames, never stopped: what a killed run must give."""
    run_dir = tmp_path_factory.mktemp("never_stopped")
    _rlctl("train", *WORKERS, f"hydra.run.dir={run_dir}")
    return run_dir


def _kill_at_a_checkpoint_and_resume(args, run_dir, env=None):
    proc = subprocess.Popen(
        [RLCTL, "train", *args, f"hydra.run.dir={run_dir}"],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    landed = run_dir / "checkpoints" / f"{768:012d}"
    deadline = time.time() + 300
    while time.time() < deadline and not landed.exists() and proc.poll() is None:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    assert proc.wait() == -signal.SIGKILL, "the run ended before it was killed"
    assert not (run_dir / "checkpoints" / f"{1536:012d}").exists()  # frames left to resume
    return _rlctl("train", *args, f"resume={run_dir}", env=env)


def _same_run(run_dir, never_stopped):
    assert _numbers(run_dir) == _numbers(never_stopped)  # frames: no gap, no duplicate
    ours, theirs = (read_policy(d / "policy.pt")["actor"] for d in (run_dir, never_stopped))
    assert ours.keys() == theirs.keys() and all(torch.equal(ours[k], theirs[k]) for k in ours)


def test_killed_process_workers_resume_bit_for_bit(never_stopped, tmp_path):
    """Each worker's env, carrier and torch RNG are in the checkpoint (TorchRL's map_fn)."""
    resumed = _kill_at_a_checkpoint_and_resume(WORKERS, tmp_path / "run")
    assert "not bit for bit" not in resumed.stderr
    _same_run(tmp_path / "run", never_stopped)


def test_a_killed_ray_run_resumes_bit_for_bit(cluster, never_stopped, tmp_path):
    address, env = cluster
    args = [*WORKERS, "collector.backend=ray", f"collector.ray.address={address}"]
    resumed = _kill_at_a_checkpoint_and_resume(args, tmp_path / "run", env=env)
    assert "not bit for bit" not in resumed.stderr
    _same_run(tmp_path / "run", never_stopped)  # Ray and processes: the same run


def test_sweeps_through_the_ray_and_submitit_launchers_run_the_same_jobs(cluster, tmp_path):
    address, env = cluster
    launchers = {
        "ray": [
            "hydra/launcher=ray",
            f"hydra.launcher.ray.init.address={address}",
            "hydra.launcher.ray.remote.num_cpus=1",
        ],
        "submitit": ["hydra/launcher=submitit_local"],
    }
    for name, launcher in launchers.items():
        sweep = tmp_path / name
        _rlctl("train", "-m", *launcher, *TINY, "seed=0,1", f"hydra.sweep.dir={sweep}", env=env)
        table = (sweep / "sweep.md").read_text()
        assert "0 of 2 jobs not ok" in table and table.count("| ok |") == 2, table
    for job in ("0", "1"):
        assert _numbers(tmp_path / "ray" / job) == _numbers(tmp_path / "submitit" / job)
    assert _numbers(tmp_path / "ray" / "0") != _numbers(tmp_path / "ray" / "1")
    _rlctl("compare", str(tmp_path / "ray"), "--no-recording")
    table = (tmp_path / "ray" / "compare" / "compare.md").read_text()
    assert "| all runs | rl | spawn_ahead | 2 |" in table  # the two seeds, as replicates
