"""Checkpoints and policy files: written atomically, read with ``weights_only=True``.

A checkpoint is a directory ``checkpoints/<frames>/`` holding ``state.pt`` (networks,
optimizers, alpha, counters, RNG state, episodes in flight, the config) and
``replay_buffer/``; it is built under a temporary name and renamed into place, then
``checkpoints/latest`` (a text file) is replaced to point at it. A SIGKILL at any moment
leaves the previous checkpoint whole.
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

from omegaconf import OmegaConf

from rlctl.output.atomic import atomic_path, atomic_write_text
from rlctl.output.provenance import provenance
from rlctl.policies.files import (
    BUFFER_FORMAT,
    CHECKPOINT_FORMAT,
    POLICY_FORMAT,
    ArtifactError,
    read_payload,
    write_payload,
)
from rlctl.policies.learned import train_config_from_yaml
from rlctl.schema.train import RaySpec, TrainConfig

KEEP = 2
"""Checkpoints kept on disk: the newest and the one before it."""
BEST_POLICY = "best_policy.pt"


def save_checkpoint(run_dir: Path, frames: int, state: dict, dump_buffer) -> Path:
    """``dump_buffer(dir)`` writes the replay buffer (a no-op for on-policy algorithms)."""
    root = run_dir / "checkpoints"
    root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=root, prefix=".tmp-"))
    write_payload(tmp / "state.pt", {"format": CHECKPOINT_FORMAT, **state})
    dump_buffer(tmp / "replay_buffer")
    best = run_dir / BEST_POLICY
    if best.exists():  # the best policy as of these frames: a resume restores it with them
        shutil.copy2(best, tmp / BEST_POLICY)
    final = root / f"{frames:012d}"
    if final.exists():
        shutil.rmtree(final)
    os.replace(tmp, final)
    atomic_write_text(root / "latest", final.name + "\n")
    done = sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith("."))
    for old in done[:-KEEP]:
        shutil.rmtree(old)
    for stale in root.glob(".tmp-*"):
        shutil.rmtree(stale, ignore_errors=True)
    return final


def latest_checkpoint(run_dir: Path) -> Path | None:
    """The checkpoint ``checkpoints/latest`` points at, or None before the first.

    A pointer to a missing or unreadable checkpoint falls back to the newest intact one
    before it, and says so on stderr: the run loses frames, not itself.
    """
    root = run_dir / "checkpoints"
    pointer = root / "latest"
    if not pointer.exists():
        return None
    path = root / pointer.read_text().strip()
    if _intact(path):
        return path
    earlier = [p for p in root.iterdir() if p.is_dir() and p.name.isdigit() and p.name < path.name]
    for older in sorted(earlier, reverse=True):
        if _intact(older):
            print(
                f"warning: {pointer} points at {path}, which is damaged; resuming from {older}",
                file=sys.stderr,
            )
            return older
    raise ArtifactError(
        f"{pointer} points at {path}, which is damaged, and no older checkpoint is whole"
    )


def _intact(path: Path) -> bool:
    """Its state reads back, and so does its replay buffer when it has one."""
    try:
        load_checkpoint(path)
        if (path / "replay_buffer").exists():
            read_payload(path / "replay_buffer" / "buffer.pt", BUFFER_FORMAT)
    except ArtifactError:
        return False
    return True


def resume_from(run_dir: Path, config_yaml: str) -> tuple[Path, dict]:
    """(checkpoint path, its state) to continue ``run_dir`` with a run of ``config_yaml``.

    Refuses a directory without checkpoints and a config other than the one it was run with.
    """
    path = latest_checkpoint(Path(run_dir))
    if path is None:
        raise ArtifactError(f"resume={run_dir}: no checkpoints/latest in it")
    state = load_checkpoint(path)
    # compare as today's schema writes it: a run from before a schema change still resumes
    if run_config_yaml(train_config_from_yaml(state["config"], path)) != config_yaml:
        raise ArtifactError(
            f"resume={run_dir}: its config differs from this run's; resume with the "
            "same overrides (see its .hydra/overrides.yaml)"
        )
    return path, state


def restore_best_policy(checkpoint: Path, run_dir: Path) -> None:
    """Put back the best policy the checkpoint saw, or none if it saw none: a
    ``best_policy.pt`` written after the checkpoint belongs to frames the resume re-runs."""
    saved, live = checkpoint / BEST_POLICY, run_dir / BEST_POLICY
    if saved.exists():
        with atomic_path(live) as tmp:
            shutil.copy2(saved, tmp)
    else:
        live.unlink(missing_ok=True)


def load_checkpoint(path: Path) -> dict:
    """The ``state.pt`` payload of checkpoint directory ``path`` (see ``save_checkpoint``)."""
    return read_payload(path / "state.pt", CHECKPOINT_FORMAT)


def run_config_yaml(cfg: TrainConfig) -> str:
    """What defines the run: the config without the way it was launched (the resume, the
    progress bar, where the collectors run: Ray and processes give the same numbers)."""
    where = replace(cfg.collector, backend="local", ray=RaySpec())
    return OmegaConf.to_yaml(
        OmegaConf.structured(replace(cfg, resume=None, progress=True, collector=where))
    )


def save_policy(path: Path, *, actor_state: dict, config_yaml: str, info: dict) -> None:
    """A small, self-describing policy file: the actor and the config that trained it."""
    write_payload(
        path,
        {
            "format": POLICY_FORMAT,
            "actor": actor_state,
            "config": config_yaml,
            "provenance": provenance(),
            **info,
        },
    )
