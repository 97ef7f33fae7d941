"""Checkpoints and policy files: written atomically, read with ``weights_only=True``.

A checkpoint is a directory ``checkpoints/<frames>/`` holding ``state.pt`` (networks,
optimizers, alpha, counters, RNG states, the config) and ``replay_buffer/``; it is built
under a temporary name and renamed into place, then ``checkpoints/latest`` (a text file)
is replaced to point at it. A SIGKILL at any moment leaves the previous checkpoint whole.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import torch

from rlctl.output.atomic import atomic_write_text
from rlctl.policies.files import (
    CHECKPOINT_FORMAT,
    POLICY_FORMAT,
    ArtifactError,
    read_payload,
    write_payload,
)

KEEP = 2
"""Checkpoints kept on disk: the newest and the one before it."""


def save_checkpoint(run_dir: Path, frames: int, state: dict, dump_buffer) -> Path:
    """``dump_buffer(dir)`` writes the replay buffer (a no-op for on-policy algorithms)."""
    root = run_dir / "checkpoints"
    root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=root, prefix=".tmp-"))
    torch.save({"format": CHECKPOINT_FORMAT, **state}, tmp / "state.pt")
    dump_buffer(tmp / "replay_buffer")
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
    """The checkpoint ``checkpoints/latest`` points at, or None before the first."""
    pointer = run_dir / "checkpoints" / "latest"
    if not pointer.exists():
        return None
    path = run_dir / "checkpoints" / pointer.read_text().strip()
    if not (path / "state.pt").exists():
        raise ArtifactError(f"{pointer} points at {path}, which holds no state.pt")
    return path


def load_checkpoint(path: Path) -> dict:
    """The ``state.pt`` payload of checkpoint directory ``path`` (see ``save_checkpoint``)."""
    return read_payload(path / "state.pt", CHECKPOINT_FORMAT)


def save_policy(path: Path, *, actor_state: dict, config_yaml: str, info: dict) -> None:
    """A small, self-describing policy file: the actor and the config that trained it."""
    write_payload(
        path, {"format": POLICY_FORMAT, "actor": actor_state, "config": config_yaml, **info}
    )
