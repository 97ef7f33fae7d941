"""The ``device`` key: where the batched simulator, the networks and the buffers live.

``cpu`` (the default: every shipped number was measured there), ``cuda`` / ``cuda:N``, or
``auto`` (the first CUDA device when torch sees one, else the CPU). The simulator is pure
tensor code, so it runs wherever its tensors are; results on a GPU agree with the CPU's to
float32 rounding, not bit for bit (other kernels, other summation orders).
"""

from __future__ import annotations

import re

import torch

from rlctl.schema.checks import require

DEVICES = "cpu, cuda, cuda:N or auto"


def validate_device(value: str, key: str = "device") -> None:
    """A device name this machine has: ``cuda`` where torch sees no GPU is refused here,
    not deep inside the first tensor copy."""
    require(
        value in ("cpu", "auto", "cuda") or re.fullmatch(r"cuda:\d+", value) is not None,
        key,
        value,
        DEVICES,
    )
    if value.startswith("cuda"):
        count = torch.cuda.device_count()
        index = int(value.partition(":")[2] or 0)
        have = f"cuda:0..cuda:{count - 1}, " if count else ""
        require(
            index < count,
            key,
            value,
            f"{have}cpu or auto (torch sees {count} CUDA device(s) here)",
        )


def resolve_device(value: str) -> torch.device:
    """The ``torch.device`` a validated ``device`` value names (``auto`` resolved)."""
    if value == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(value)
