"""Where a result came from: the code's git commit (and whether the tree was dirty), the
package versions and the host. Written into every run directory (``provenance.json``) and
every policy and grid file, so a number can be traced to the code that made it."""

from __future__ import annotations

import functools
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path

PACKAGES = ("rlctl", "torch", "torchrl", "tensordict", "numpy", "hydra-core", "rerun-sdk")
"""The packages whose versions decide the numbers (and the recordings)."""


ROOT = Path(__file__).resolve().parents[2]
"""The checkout rlctl runs from, when it runs from one (an editable install)."""


def _git(*args: str) -> str | None:
    root = ROOT
    try:
        out = subprocess.run(
            ["git", "-C", str(root), *args], capture_output=True, text=True, timeout=10
        )
    except (OSError, subprocess.TimeoutExpired):
        return None  # no git on this machine
    return out.stdout.strip() if out.returncode == 0 else None


def _version(package: str) -> str | None:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return None


@functools.cache
def provenance() -> dict:
    """Plain data (strings, a bool, None): it goes into ``weights_only`` files as it is.

    ``git_commit`` is None when rlctl does not run from a git checkout (an installed wheel).
    """
    top = _git("rev-parse", "--show-toplevel")  # rlctl's own checkout, not one it sits in
    ours = top is not None and Path(top).resolve() == ROOT
    commit = _git("rev-parse", "HEAD") if ours else None
    status = _git("status", "--porcelain", "--untracked-files=no") if commit else None
    return {
        "git_commit": commit,
        "git_dirty": None if status is None else bool(status),
        "python": platform.python_version(),
        "packages": {name: _version(name) for name in PACKAGES},
        "host": platform.node(),
        "platform": platform.platform(),
    }


def code_label() -> str:
    """The code a measurement ran: its short commit, and whether tracked files differed."""
    made = provenance()
    if made["git_commit"] is None:
        return "no git checkout"
    return made["git_commit"][:7] + (" + uncommitted changes" if made["git_dirty"] else "")


def run_provenance() -> dict:
    """``provenance()`` plus the command line: for the run directory only, not for the
    policy and grid files, which travel (an override may hold what should not)."""
    return {**provenance(), "argv": " ".join(sys.argv)}
