"""The main job's wall time, the whole CLI, at this checkout and at an earlier commit.

    .venv/bin/python experiments/benchmark_main_job.py --against REV
        # -> experiments/results/benchmark_main_job.md

``rlctl eval`` on the seven controllers that were the defaults, and on the defaults since
(those seven and ``reference``, which issue J asks the main job to show), the same
controllers at both commits, each run at this checkout and at ``REV`` (a git worktree),
alternately, ``--repeats`` times; the wall time of each run (imports, files and
all) and whether ``metrics.csv`` is byte for byte the same at both commits. Run them one
after the other on an otherwise idle machine: the times of the two commits are only
comparable side by side, as the machine's speed drifts.
"""

from __future__ import annotations

import argparse
import filecmp
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rlctl.output.atomic import atomic_write_text  # noqa: E402
from rlctl.output.provenance import code_label  # noqa: E402

SEVEN = "rl,proportional,proportional+safeguards,proportional_paper,pursuit,intercept,"
SEVEN += "random+safeguards"
WITHOUT_REFERENCE = [f"controllers=[{SEVEN}]"]  # the defaults before the reference joined
WITH_REFERENCE = [f"controllers=[{SEVEN},reference]"]  # the defaults since


def _run(tree: Path, overrides: list[str], run_dir: Path) -> float:
    """Wall seconds of ``rlctl eval`` run from ``tree``'s sources."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    command = [sys.executable, "-m", "rlctl.cli", "eval", *overrides, f"hydra.run.dir={run_dir}"]
    start = time.perf_counter()
    run = subprocess.run(command, cwd=tree, env=env, capture_output=True, text=True)
    if run.returncode != 0:
        raise SystemExit(f"rlctl eval failed in {tree}:\n{run.stderr[-3000:]}")
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--against", required=True, help="the earlier commit (git revision)")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--out", default=str(ROOT / "experiments/results/benchmark_main_job.md"))
    args = parser.parse_args()
    here = code_label()
    with tempfile.TemporaryDirectory() as tmp:
        old = Path(tmp) / "old"
        subprocess.run(
            ["git", "worktree", "add", "-q", "--detach", str(old), args.against],
            cwd=ROOT,
            check=True,
        )
        try:
            rows = _measure(old, Path(tmp), args.repeats)
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(old)], cwd=ROOT)
            subprocess.run(["git", "worktree", "prune"], cwd=ROOT)
    lines = [
        "# The main job's wall time, two commits side by side",
        "",
        f"Command: `.venv/bin/python experiments/benchmark_main_job.py --against {args.against}` "
        f"({platform.machine()}, {len(os.sched_getaffinity(0))} cores); `rlctl eval` through "
        f"the CLI, imports and files included, {args.repeats} runs each, alternately; "
        f"this checkout = {here}.",
        "",
        f"| controllers | {args.against} (s) | this checkout (s) | ratio | metrics.csv identical |",
        "|---|---|---|---|---|",
        *rows,
        "",
    ]
    atomic_write_text(Path(args.out), "\n".join(lines))
    print("\n".join(lines))


def _measure(old: Path, tmp: Path, repeats: int) -> list[str]:
    rows = []
    cases = (
        ("seven controllers", WITHOUT_REFERENCE),
        ("defaults (seven + reference)", WITH_REFERENCE),
    )
    for case, (name, overrides) in enumerate(cases):  # run dirs by number: Hydra parses them
        times: dict[str, list[float]] = {"old": [], "new": []}
        for k in range(repeats):
            pair = (("old", old), ("new", ROOT))
            for label, tree in pair if k % 2 == 0 else pair[::-1]:  # neither always first
                times[label].append(_run(tree, overrides, tmp / f"case{case}-{label}-{k}"))
                print(f"{name} {label}: {times[label][-1]:.1f} s", flush=True)
        same = filecmp.cmp(
            tmp / f"case{case}-old-0" / "metrics.csv",
            tmp / f"case{case}-new-0" / "metrics.csv",
            False,
        )
        a, b = (statistics.median(times[x]) for x in ("old", "new"))
        spread = (
            ", ".join(f"{t:.1f}" for t in times["old"]),
            ", ".join(f"{t:.1f}" for t in times["new"]),
        )
        rows.append(
            f"| {name} | {a:.1f} ({spread[0]}) | {b:.1f} ({spread[1]}) | {b / a:.2f} | "
            f"{'yes' if same else 'NO'} |"
        )
    return rows


if __name__ == "__main__":
    main()
