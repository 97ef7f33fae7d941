"""The one checked loader and writer of policy, grid and checkpoint files.

Every file is a plain dict of tensors, numbers and strings with a ``format`` tag, read with
``torch.load(weights_only=True)`` (no pickled code runs) and written atomically. Each also
carries the SHA-256 of its content: torch does not check its zip's CRCs, so flipped bytes
in a tensor would otherwise load as silently wrong weights or actions.
"""

from __future__ import annotations

import copy
import hashlib
import sys
from pathlib import Path

import torch

from rlctl.output.atomic import atomic_path
from rlctl.schema.checks import ArtifactError

POLICY_FORMAT = "rlctl-policy-1"
GRID_FORMAT = "rlctl-grid-1"
CHECKPOINT_FORMAT = "rlctl-checkpoint-1"
BUFFER_FORMAT = "rlctl-replay-buffer-1"
TRUST_MAP_FORMAT = "rlctl-trust-map-1"
CERTIFICATE_FORMAT = "rlctl-certificate-1"
DIGEST_KEY = "content_sha256"


def read_payload(path: Path, expected_format: str) -> dict:
    """The dict stored at ``path``, if it carries ``expected_format``."""
    path = Path(path)
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise ArtifactError(f"{path}: no such file") from None
    except Exception as err:  # truncated, not a torch file, or objects that need code
        raise ArtifactError(f"{path}: unreadable ({_why(err)})") from err
    if not isinstance(payload, dict) or payload.get("format") != expected_format:
        found = payload.get("format") if isinstance(payload, dict) else type(payload).__name__
        raise ArtifactError(f"{path}: format {found!r}, expected {expected_format!r}")
    stored = payload.pop(DIGEST_KEY, None)
    if stored is None:  # written before files were stamped: still checked for values
        print(
            f"warning: {path}: no content hash (written by an older rlctl), integrity not "
            "checked; re-save it to stamp it",
            file=sys.stderr,
        )
    elif stored != content_digest(payload):
        raise ArtifactError(f"{path}: content does not match its SHA-256 (corrupted or edited)")
    return payload


def tree_to(value, device: torch.device):
    """``value`` (nested dicts and lists of tensors, as a payload holds) with every tensor
    on ``device``: what was read onto the CPU goes back where the run computes."""
    if isinstance(value, torch.Tensor):
        return value.to(device)
    if isinstance(value, dict):  # a copy of the same class: state dicts carry _metadata
        out = copy.copy(value)
        for key, item in value.items():
            out[key] = tree_to(item, device)
        return out
    if isinstance(value, list | tuple):
        return type(value)(tree_to(v, device) for v in value)
    return value


def content_digest(value) -> str:
    """SHA-256 over a payload's content: keys, types, tensor dtypes, shapes and bytes."""
    h = hashlib.sha256()
    _feed(h, value)
    return h.hexdigest()


def _feed(h, value) -> None:
    if isinstance(value, torch.Tensor):
        t = value.detach().cpu().contiguous()
        h.update(f"T{t.dtype}{tuple(t.shape)}".encode())
        if t.numel():  # the tensor's own buffer, not a copy (replay buffers are large)
            h.update(t.reshape(-1).view(torch.uint8).numpy())
    elif isinstance(value, dict):
        h.update(f"D{len(value)}".encode())
        for key in sorted(value, key=repr):
            _feed(h, key)
            _feed(h, value[key])
    elif isinstance(value, list | tuple):
        h.update(f"L{len(value)}".encode())
        for item in value:
            _feed(h, item)
    else:
        h.update(f"V{type(value).__name__}:{value!r}".encode())


def _why(err: Exception) -> str:
    """torch's reason, without its advice to retry with ``weights_only=False``: that retry
    would run whatever code the file carries, which rlctl never does."""
    if "weights_only" in str(err):
        return "it holds objects that only running code from the file could rebuild: refused"
    return f"{type(err).__name__}: {str(err).splitlines()[0] if str(err) else 'no detail'}"


def file_format(path: Path) -> str | None:
    """The format tag of the file at ``path``; None for a directory or a foreign file."""
    path = Path(path)
    if not path.is_file():
        return None
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception:
        return None
    return payload.get("format") if isinstance(payload, dict) else None


def write_payload(path: Path, payload: dict) -> None:
    """``torch.save`` atomically; ``payload`` must carry its ``format`` tag."""
    if "format" not in payload:
        raise ValueError("every file rlctl writes carries its format tag")
    content = {k: v for k, v in payload.items() if k != DIGEST_KEY}  # a re-save re-stamps
    stamped = {**content, DIGEST_KEY: content_digest(content)}
    with atomic_path(Path(path)) as tmp:
        torch.save(stamped, tmp)


def policy_path(path: Path) -> Path:
    """The policy file ``path`` names: the file itself, or a run directory's best/last policy."""
    path = Path(path)
    if not path.is_dir():
        return path
    for name in ("best_policy.pt", "policy.pt"):
        if (path / name).exists():
            return path / name
    raise ArtifactError(f"{path}: a run directory without best_policy.pt or policy.pt")


def read_policy(path: Path) -> dict:
    """A policy file's payload; ``path`` may be the file or a run directory holding it."""
    return read_payload(policy_path(path), POLICY_FORMAT)


def file_sha256(path: Path) -> str:
    """Hex SHA-256 of the file's bytes (a grid records its source policy's)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()
