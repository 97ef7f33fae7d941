"""``train.csv``, one row per collected batch, mirrored to a TorchRL logger."""

from __future__ import annotations

import csv
from pathlib import Path

from omegaconf import OmegaConf
from torchrl.record.loggers import get_logger

from rlctl.output.atomic import atomic_write_text


def fmt(x: float) -> str:
    """A number as train.csv writes it: 6 significant digits."""
    return f"{x:.6g}"


class TrainCsv:
    """train.csv; on resume it is cut back to the checkpoint's frames.

    Each row also goes to a TorchRL logger (``logger.backend``: csv, tensorboard, wandb,
    mlflow) under ``run_dir/logs/<run name>``, with namespaced tags: ``train/<metric>``,
    ``eval/<scenario>/<metric>`` (every periodic-eval scenario), ``time/<clock>``; the
    run's config goes to its hyperparameters.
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

    def __init__(self, path: Path, resume_frames: int | None, fields: list[str], logging: dict):
        """``logging``: ``backend``, ``run_name``, ``hparams`` (flat)."""
        self.path, self.fields = path, fields
        backend, name = logging["backend"], logging["run_name"]
        folder = path.parent / "logs" / name / "scalars"
        self.logger = get_logger(
            backend, logger_name=str(path.parent / "logs"), experiment_name=name
        )
        rows = []
        if resume_frames is not None and path.exists():
            with open(path, newline="") as f:
                rows = [r for r in csv.DictReader(f) if int(r["frames"]) <= resume_frames]
            if backend == "csv":
                _cut_scalars(folder, resume_frames)
            elif backend == "tensorboard":
                _purge_events(self.logger.experiment, resume_frames)
        if resume_frames is None:
            self.logger.log_hparams(logging["hparams"])
        self.rows = rows
        self._flush()

    def append(self, row: dict, evals: dict | None = None) -> None:
        """Add a row (missing fields empty), rewrite train.csv, log its numbers to the logger.

        ``row`` must hold ``frames``: it is the logger's step. ``evals``: the periodic
        evaluation of this row, ``{scenario: summary}``, every scenario logged.
        """
        self.rows.append({k: row.get(k, "") for k in self.fields})
        self._flush()
        step = int(row["frames"])
        for key, value in row.items():
            if key in TAGS and value != "":
                self.logger.log_scalar(TAGS[key], float(value), step=step)
            elif key in self.fields and value != "" and key != "frames" and key[:5] != "eval_":
                self.logger.log_scalar(f"train/{key}", float(value), step=step)
        for scenario, summary in (evals or {}).items():
            for metric in ("mean_approach_speed", "compliant", "success_rate"):
                tag = f"eval/{scenario}/{metric}"
                self.logger.log_scalar(tag, float(summary[metric]), step=step)

    def _flush(self) -> None:
        lines = [",".join(self.fields)]
        lines += [",".join(str(r[k]) for k in self.fields) for r in self.rows]
        atomic_write_text(self.path, "\n".join(lines) + "\n")


TAGS = {"wall_time": "time/wall", "eval_time": "time/eval"}
"""train.csv columns logged under their own namespace; the other numbers go to ``train/``."""


def hyperparameters(config_yaml: str) -> dict:
    """The run's config flattened to ``a.b`` keys of scalars (lists as text), as every
    TorchRL logger's ``log_hparams`` takes them (TensorBoard's takes no lists)."""
    flat = {}

    def walk(tree, prefix: str) -> None:
        for key, value in tree.items():
            if isinstance(value, dict):
                walk(value, f"{prefix}{key}.")
            elif value is None or isinstance(value, list):
                flat[f"{prefix}{key}"] = str(value)
            else:
                flat[f"{prefix}{key}"] = value

    walk(OmegaConf.to_container(OmegaConf.create(config_yaml)), "")
    return flat


def run_name(run_dir: Path, variant: str, algo: str, seed: int) -> str:
    """What a logger calls the run: variant, algorithm, seed and the run directory's name
    (a sweep's job number or a timestamp), so the runs of a sweep are told apart."""
    return f"{variant}_{algo}_seed{seed}_{run_dir.name}"


def _purge_events(writer, frames: int) -> None:
    """What ``SummaryWriter(purge_step=...)`` writes: TensorBoard then hides the events a
    killed run logged past the checkpoint, so a resumed run shows each frame count once."""
    # the tensorboard extra: imported only by a resumed tensorboard run
    from tensorboard.compat.proto.event_pb2 import Event, SessionLog

    start = SessionLog(status=SessionLog.START)  # hides steps >= its step: keep ``frames``
    writer.file_writer.add_event(Event(step=frames + 1, session_log=start))


def _cut_scalars(folder: Path, frames: int) -> None:
    """TorchRL's CSV logger appends ``step,value`` rows: drop those past the checkpoint, so
    a resumed run logs each frame count once."""
    for path in folder.rglob("*.csv"):
        kept = [line for line in path.read_text().splitlines() if int(line.split(",")[0]) <= frames]
        atomic_write_text(path, "".join(f"{line}\n" for line in kept))
