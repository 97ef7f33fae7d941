"""Re-run the 13 findings of the reliability probe (issue I) through the real CLI.

Each probe replays what the hostile user did and records what rlctl does now: the exit code,
the one line it printed and whether any file changed. Writes
``experiments/results/reliability.md``:

    python experiments/reliability_probe.py   # about 3 minutes on 2 cores
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from tests.conftest import TINY_TRAIN  # noqa: E402 - the tests' tiny training budget

RLCTL = str(Path(sys.executable).with_name("rlctl"))
POLICY = ROOT / "experiments" / "policies" / "sac_heading_safeguards.pt"
TINY = [*TINY_TRAIN, "eval.final_episodes=2"]
EVAL = ["episodes=2", "scenarios=[catch_up]", "controllers=[proportional]", "record.episodes=0"]


class Evil:
    """Unpickling it would leave a marker file: the probe's payload."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def rlctl(*args, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([RLCTL, *args], capture_output=True, text=True, cwd=cwd)


def last_line(run: subprocess.CompletedProcess) -> str:
    lines = [line for line in run.stderr.splitlines() if "Warning" not in line and line.strip()]
    lines = [line for line in lines if not line.startswith(("  ", "warnings.warn"))]
    return lines[-1][:300] if lines else ""


def snapshot(directory: Path) -> dict:
    return {p: p.read_bytes() for p in sorted(directory.rglob("*")) if p.is_file()}


def train(run_dir: Path, *extra) -> subprocess.CompletedProcess:
    return rlctl("train", *TINY, *extra, f"hydra.run.dir={run_dir}")


def numbers(run_dir: Path) -> list[str]:
    return [r.rsplit(",", 2)[0] for r in (run_dir / "train.csv").read_text().splitlines()]


def probe_pickle(tmp: Path) -> str:
    run = tmp / "p1"
    train(run, "collector.total_frames=512")
    latest = run / "checkpoints" / (run / "checkpoints" / "latest").read_text().strip()
    marker = tmp / "pwned"
    torch.save(Evil(marker), latest / "replay_buffer" / "prefetch.pkl")
    ok = rlctl("train", *TINY, "collector.total_frames=512", f"resume={run}")
    torch.save({"format": "rlctl-checkpoint-1", "x": Evil(marker)}, latest / "state.pt")
    bad = rlctl("train", *TINY, "collector.total_frames=512", f"resume={run}")
    return (
        f"a planted `prefetch.pkl` is never opened (resume rc {ok.returncode}); a pickled "
        f"`state.pt`: rc {bad.returncode}, `{last_line(bad)}`; code ran: {marker.exists()}"
    )


def probe_domain(tmp: Path) -> str:
    run = rlctl(
        "eval",
        *EVAL,
        "env.a_lat_max=1",
        "scenarios=[full_trajectory]",
        f"hydra.run.dir={tmp / 'p2'}",
    )
    return f"rc {run.returncode}, `{last_line(run)}`; run dir left: {(tmp / 'p2').exists()}"


def probe_resume_cwd(tmp: Path) -> str:
    run = tmp / "p3"
    train(run, "collector.total_frames=512")
    (run / "policy.pt").unlink()
    elsewhere = tmp / "cwd"
    elsewhere.mkdir()
    res = rlctl("train", *TINY, "collector.total_frames=512", f"resume={run}", cwd=elsewhere)
    return (
        f"rc {res.returncode}; policy.pt back in the resumed dir: {(run / 'policy.pt').exists()}"
        f"; a new dir under the cwd: {any(elsewhere.iterdir())}"
    )


def probe_grid(tmp: Path) -> str:
    grid_dir = tmp / "grid"
    rlctl(
        "discretize",
        f"policy={POLICY}",
        "grid.dx=3000",
        "grid.dy=3000",
        "grid.dtheta=15",
        f"hydra.run.dir={grid_dir}",
    )
    raw = bytearray((grid_dir / "grid.pt").read_bytes())
    for i in range(len(raw) // 2, len(raw) // 2 + 400):
        raw[i] ^= 0xFF
    (tmp / "flipped.pt").write_bytes(bytes(raw))
    out = []
    for name in ("flipped.pt",):
        ev = rlctl(
            "eval", *EVAL, "controllers=[grid]", f"grid={tmp / name}", f"hydra.run.dir={tmp / 'p4'}"
        )
        ex = rlctl("export-c", f"grid={tmp / name}", f"hydra.run.dir={tmp / 'p4c'}")
        out.append(f"eval rc {ev.returncode} `{last_line(ev)}`; export-c rc {ex.returncode}")
    return "; ".join(out)


def probe_refused_resume(tmp: Path) -> str:
    run = tmp / "p5"
    train(run, "collector.total_frames=512")
    before = snapshot(run)
    res = rlctl(
        "train",
        *TINY,
        "collector.total_frames=512",
        f"resume={run}",
        "algo.utd_ratio=0.2",
        f"hydra.run.dir={run}",
    )
    return f"rc {res.returncode}, `{last_line(res)}`; files changed: {snapshot(run) != before}"


def probe_bit_identity(tmp: Path) -> str:
    frames = ["collector.total_frames=3072"]
    whole, run = tmp / "p6a", tmp / "p6b"
    train(whole, *frames)
    for checkpoint, delay in ((512, 0.0), (1280, 0.15), (2048, 0.3)):
        resume = [f"resume={run}"] if (run / "checkpoints").exists() else []
        cmd = [RLCTL, "train", *TINY, *frames, *resume, f"hydra.run.dir={run}"]
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        landed = run / "checkpoints" / f"{checkpoint:012d}"
        deadline = time.time() + 240
        while not landed.exists() and proc.poll() is None and time.time() < deadline:
            time.sleep(0.02)
        time.sleep(delay)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    train(run, *frames, f"resume={run}")
    a = torch.load(whole / "policy.pt", weights_only=True)["actor"]
    b = torch.load(run / "policy.pt", weights_only=True)["actor"]
    same_policy = all(torch.equal(a[k], b[k]) for k in a)
    logged = next(run.glob("logs/*/scalars/train/updates.csv")).read_text().splitlines()
    steps = [int(line.split(",")[0]) for line in logged]
    return (
        f"3 SIGKILLs (after checkpoints 512, 1280, 2048 + 0/0.15/0.3 s): train.csv identical "
        f"{numbers(run) == numbers(whole)}, policy.pt identical {same_policy}; "
        f"scalar log frames unique {len(steps) == len(set(steps))} ({len(steps)} rows)"
    )


def probe_batch_size(tmp: Path) -> str:
    runs = {}
    for n in (7, 64):
        rlctl(
            "eval",
            "episodes=20",
            "scenarios=[catch_up]",
            "controllers=[proportional]",
            "record.episodes=0",
            f"batch_size={n}",
            f"hydra.run.dir={tmp / f'p8_{n}'}",
        )
        runs[n] = (tmp / f"p8_{n}" / "metrics.csv").read_text()
    return f"batch_size=7 and 64: metrics.csv identical {runs[7] == runs[64]}"


def probe_compare(tmp: Path) -> str:
    good = tmp / "p9"
    rlctl("eval", *EVAL, f"hydra.run.dir={good}")
    text = (good / "metrics.csv").read_text()
    (good / "metrics.csv").write_text(text[: len(text) - 7])
    res = rlctl("compare", str(good), "--out", str(tmp / "p9c"), "--no-recording")
    (tmp / "file.txt").write_text("x")
    res2 = rlctl("compare", str(tmp / "file.txt"), "--out", str(tmp / "p9d"))
    return (
        f"truncated metrics.csv: rc {res.returncode} `{last_line(res)}`; a file: rc "
        f"{res2.returncode} `{last_line(res2)}`"
    )


def probe_typos(tmp: Path) -> str:
    out = []
    for bad in ("+env.vmin=80", "env.v_max=inf"):
        res = rlctl("eval", *EVAL, bad, f"hydra.run.dir={tmp / 'p10'}")
        out.append(f"`{bad}`: rc {res.returncode} `{last_line(res)}`")
    return "; ".join(out) + f"; run dir left: {(tmp / 'p10').exists()}"


def probe_errors(tmp: Path) -> str:
    (tmp / "in_the_way").write_text("a file where the run directory should go")
    cases = {
        "ConfigError": ["eval", "batch_size=0"],
        "CheckpointError": ["train", "resume=/no/such/run"],
        "GridError": ["eval", "controllers=[grid]", f"grid={POLICY}"],
        "unwritable run dir": ["eval", *EVAL, f"hydra.run.dir={tmp / 'in_the_way' / 'run'}"],
    }
    out = []
    for name, argv in cases.items():
        if not any(a.startswith("hydra.run.dir") for a in argv):
            argv = [*argv, f"hydra.run.dir={tmp / 'p11'}"]
        res = rlctl(*argv)
        out.append(f"{name}: rc {res.returncode}, traceback {'Traceback' in res.stderr}")
    return "; ".join(out) + f"; run dir left: {(tmp / 'p11').exists()}"


def probe_concurrent(tmp: Path) -> str:
    run = tmp / "p12"
    cmd = [
        RLCTL,
        "eval",
        "episodes=4000",
        "scenarios=[close_up,catch_up,train]",
        "controllers=[proportional,pursuit]",
        "record.episodes=0",
        f"hydra.run.dir={run}",
    ]
    first = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 60
    while not (run / ".rlctl-lock").exists() and time.time() < deadline:
        time.sleep(0.05)
    second = subprocess.run(cmd, capture_output=True, text=True)
    running = first.poll() is None
    first.wait()
    return (
        f"second run, while the first was running ({running}): rc {second.returncode} "
        f"`{last_line(second)}`; first rc {first.returncode}"
    )


def probe_latest(tmp: Path) -> str:
    run = tmp / "p13"
    train(run, "collector.total_frames=768")
    latest = run / "checkpoints" / (run / "checkpoints" / "latest").read_text().strip()
    (latest / "state.pt").write_bytes(b"garbage")
    (run / "policy.pt").unlink()
    res = rlctl("train", *TINY, "collector.total_frames=768", f"resume={run}")
    warn = next((line for line in res.stderr.splitlines() if "damaged" in line), "")
    cmp = rlctl("compare", str(run / "train.csv"), "--out", str(tmp / "p13c"))
    return f"resume rc {res.returncode}: `{warn[:200]}`; compare FILE: `{last_line(cmp)}`"


PROBES = [
    ("1. code execution on `train resume=` (a pickled prefetch.pkl, then state.pt)", probe_pickle),
    ("2. guarantee broken on accepted physics (`env.a_lat_max=1`)", probe_domain),
    ("3. resume without `hydra.run.dir`", probe_resume_cwd),
    ("4. grid contents never checked (400 flipped bytes)", probe_grid),
    ("5. a refused resume overwrites `.hydra/`", probe_refused_resume),
    ("6./7. resumed != uninterrupted; duplicate scalar frames", probe_bit_identity),
    ("8. results depend on the batch size", probe_batch_size),
    ("9. `compare` trusts damaged files", probe_compare),
    ("10. `+env.vmin=80`, `env.v_max=inf`", probe_typos),
    ("11. user errors print tracebacks, leave run dirs", probe_errors),
    ("12. two runs into one run directory", probe_concurrent),
    ("13. a broken `checkpoints/latest`; `compare FILE`", probe_latest),
]


FOOTER = """\
Where each is kept fixed: `tests/test_files.py` (a crafted pickle at every load path,
damaged grids and policies), `tests/test_user_errors.py` (88 bad-input cases over every
command, each asserting exit 2, one line and nothing written; locks; a damaged `latest`),
`tests/test_train.py` (three SIGKILLs, bit for bit), `tests/test_random.py` (batch size),
`tests/test_compare_inputs.py`. The guarantee's domain is derived in `docs/methods.md`
(turn rate, set-point speeds, sub-steps vs the cone margin; why a_max is not a term) and
sampled at its edges by `tests/test_safeguards_property.py` (40 examples of
32 episodes: random, adversarial constant and shipped policies); 2000 episodes per scenario
in `guarantee.md`.
"""


def main() -> None:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for title, probe in PROBES:
            t0 = time.perf_counter()
            result = probe(Path(tmp)).replace(tmp, "$TMP")
            rows.append(f"| {title} | {result} | {time.perf_counter() - t0:.0f} s |")
            print(rows[-1], flush=True)
    out = ROOT / "experiments" / "results" / "reliability.md"
    head = [
        "# The reliability probe of issue I, re-run through the CLI",
        "",
        "```bash",
        "python experiments/reliability_probe.py",
        "```",
        "",
        "| finding | what rlctl does now | time |",
        "|---|---|---|",
    ]
    out.write_text("\n".join([*head, *rows, "", FOOTER]))


if __name__ == "__main__":
    main()
