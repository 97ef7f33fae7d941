"""``train.csv``, one row per collected batch, mirrored to a TorchRL logger."""

from __future__ import annotations

import csv
from pathlib import Path

from torchrl.record.loggers import get_logger

from rlctl.output.atomic import atomic_write_text


def fmt(x: float) -> str:
    """A number as train.csv writes it: 6 significant digits."""
    return f"{x:.6g}"


class TrainCsv:
    """train.csv; on resume it is cut back to the checkpoint's frames.

    Each row also goes to a TorchRL logger (``logger.backend``: csv, tensorboard, wandb,
    mlflow) under ``run_dir/logs``.
    """

    TAIL_FIELDS = [
        "episode_reward",
        "episodes",
        "eval_scenario",
        "eval_approach_speed",
        "eval_compliant",
        "wall_time",
        "eval_time",
    ]
    """Columns after ``frames, updates`` and the algorithm's metrics."""

    def __init__(self, path: Path, resume_frames: int | None, fields: list[str], backend="csv"):
        self.path, self.fields = path, fields
        self.logger = get_logger(
            backend, logger_name=str(path.parent / "logs"), experiment_name="train"
        )
        rows = []
        if resume_frames is not None and path.exists():
            with open(path, newline="") as f:
                rows = [r for r in csv.DictReader(f) if int(r["frames"]) <= resume_frames]
            if backend == "csv":
                _cut_scalars(path.parent / "logs" / "train" / "scalars", resume_frames)
        self.rows = rows
        self._flush()

    def append(self, row: dict) -> None:
        """Add a row (missing fields empty), rewrite train.csv, log its numbers to the logger.

        ``row`` must hold ``frames``: it is the logger's step.
        """
        self.rows.append({k: row.get(k, "") for k in self.fields})
        self._flush()
        for key, value in row.items():
            if key not in ("frames", "eval_scenario") and value != "":
                self.logger.log_scalar(key, float(value), step=int(row["frames"]))

    def _flush(self) -> None:
        lines = [",".join(self.fields)]
        lines += [",".join(str(r[k]) for k in self.fields) for r in self.rows]
        atomic_write_text(self.path, "\n".join(lines) + "\n")


def _cut_scalars(folder: Path, frames: int) -> None:
    """TorchRL's CSV logger appends ``step,value`` rows: drop those past the checkpoint, so
    a resumed run logs each frame count once."""
    for path in folder.glob("*.csv"):
        kept = [line for line in path.read_text().splitlines() if int(line.split(",")[0]) <= frames]
        atomic_write_text(path, "".join(f"{line}\n" for line in kept))
