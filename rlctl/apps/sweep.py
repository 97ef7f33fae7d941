"""Multirun bookkeeping: a failed job is recorded in its run directory, the sweep goes on,
and the sweep directory gets ``sweep.md`` listing every job and how it ended."""

from __future__ import annotations

import traceback
from pathlib import Path

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from rlctl.output.atomic import atomic_write_text

FAILED = "FAILED"
"""File a failed job leaves in its run directory: the traceback."""
DONE = ".rlctl-done"
"""File a job that ran to its end leaves in its run directory (any command)."""


def record_success(run_dir: Path) -> None:
    """Mark ``run_dir`` as a finished job, for ``job_status``."""
    atomic_write_text(run_dir / DONE, "")


def record_failure(run_dir: Path, err: BaseException) -> None:
    """Leave the traceback of ``err`` in ``run_dir/FAILED``, where ``job_status`` finds it."""
    run_dir.mkdir(parents=True, exist_ok=True)
    text = "".join(traceback.format_exception(type(err), err, err.__traceback__))
    atomic_write_text(run_dir / FAILED, text)


def job_status(run_dir: Path) -> tuple[str, str]:
    """("ok" | "failed" | "unfinished", detail) of one job's run directory."""
    failed = run_dir / FAILED
    if failed.exists():
        lines = [line for line in failed.read_text().splitlines() if line.strip()]
        return "failed", lines[-1] if lines else ""
    if (run_dir / DONE).exists() or (run_dir / "eval" / "summary.json").exists():
        return "ok", ""
    return "unfinished", ""


class SweepReport(Callback):
    """``hydra.callbacks``: after a multirun, write and print ``sweep.md``."""

    def on_multirun_end(self, config: DictConfig, **kwargs) -> None:
        """Hydra's hook after the last job: ``sweep.md``, each job's varying overrides, status."""
        sweep_dir = Path(config.hydra.sweep.dir)
        jobs = [
            (job, list(OmegaConf.load(job / ".hydra" / "overrides.yaml")))
            for job in sorted((p for p in sweep_dir.iterdir() if p.is_dir()), key=_job_order)
            if (job / ".hydra" / "overrides.yaml").exists()
        ]
        shared = set.intersection(*(set(o) for _, o in jobs)) if jobs else set()
        rows = ["| job | overrides (varying) | status | detail |", "|---|---|---|---|"]
        failed = 0
        for job, overrides in jobs:
            status, detail = job_status(job)
            failed += status != "ok"
            varying = " ".join(o for o in overrides if o not in shared)
            rows.append(f"| {job.name} | `{varying}` | {status} | {detail} |")
        text = f"# Sweep {sweep_dir}\n\n{failed} of {len(jobs)} jobs not ok. "
        text += f"Shared overrides: `{' '.join(sorted(shared))}`\n\n" + "\n".join(rows) + "\n"
        atomic_write_text(sweep_dir / "sweep.md", text)
        print(text)


def _job_order(path: Path):
    return (0, int(path.name)) if path.name.isdigit() else (1, path.name)
