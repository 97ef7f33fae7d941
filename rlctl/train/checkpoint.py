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

from rlctl.io import atomic_path, atomic_write_text

CHECKPOINT_FORMAT = "rlctl-checkpoint-1"
POLICY_FORMAT = "rlctl-policy-1"
KEEP = 2


class CheckpointError(RuntimeError):
    """A checkpoint or policy file that cannot be used, and why."""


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
    for old in sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith("."))[
        :-KEEP
    ]:
        shutil.rmtree(old)
    for stale in root.glob(".tmp-*"):
        shutil.rmtree(stale, ignore_errors=True)
    return final


def latest_checkpoint(run_dir: Path) -> Path | None:
    pointer = run_dir / "checkpoints" / "latest"
    if not pointer.exists():
        return None
    path = run_dir / "checkpoints" / pointer.read_text().strip()
    if not (path / "state.pt").exists():
        raise CheckpointError(f"{pointer} points at {path}, which holds no state.pt")
    return path


def _load(path: Path, expected_format: str) -> dict:
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise CheckpointError(f"{path}: no such file") from None
    except Exception as err:  # truncated or not a torch file
        raise CheckpointError(f"{path}: unreadable ({type(err).__name__}: {err})") from err
    if not isinstance(payload, dict) or payload.get("format") != expected_format:
        found = payload.get("format") if isinstance(payload, dict) else type(payload).__name__
        raise CheckpointError(f"{path}: format {found!r}, expected {expected_format!r}")
    return payload


def load_checkpoint(path: Path) -> dict:
    return _load(path / "state.pt", CHECKPOINT_FORMAT)


def save_policy(path: Path, *, actor_state: dict, config_yaml: str, info: dict) -> None:
    """A small, self-describing policy file: the actor and the config that trained it."""
    with atomic_path(path) as tmp:
        torch.save(
            {"format": POLICY_FORMAT, "actor": actor_state, "config": config_yaml, **info}, tmp
        )


def policy_path(path: Path) -> Path:
    """The policy file ``path`` names: the file itself, or a run directory's best/last policy."""
    path = Path(path)
    if not path.is_dir():
        return path
    for name in ("best_policy.pt", "policy.pt"):
        if (path / name).exists():
            return path / name
    raise CheckpointError(f"{path}: a run directory without best_policy.pt or policy.pt")


def load_policy_file(path: Path) -> dict:
    """Load ``policy.pt``; ``path`` may be the file or a run directory holding it."""
    return _load(policy_path(path), POLICY_FORMAT)
