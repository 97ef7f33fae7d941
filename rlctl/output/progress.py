"""Progress on stderr: a tqdm bar, or inside a sweep's job whole lines.

The jobs of a ``-m`` sweep (joblib, Ray, submitit local) share one terminal. Bars redrawn
with carriage returns by several processes overwrite each other into unreadable output, so
inside a Hydra multirun job the same tqdm prints one whole line at a time, at most every
``SWEEP_LINE_SECONDS``, each naming its job and the job's overrides.
"""

from __future__ import annotations

import io
import os
import sys

from hydra.core.hydra_config import HydraConfig
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import OverrideParseException
from hydra.types import RunMode
from tqdm import tqdm

SWEEP_LINE_SECONDS = 30.0
"""Seconds between two progress lines of one sweep job (plus the first and the last)."""
SWEEP_LINE_FORMAT = (
    "{desc}: {percentage:3.0f}% {n_fmt}/{total_fmt} {unit} [{elapsed}<{remaining}{postfix}]"
)
"""No bar in a line: percentage, counts, elapsed<remaining and the postfix."""


SWEPT_KEYS_ENV = "RLCTL_SWEPT_KEYS"
"""Environment variable: the keys a ``-m`` command line sweeps (comma-separated)."""


def mark_swept_keys(overrides: list[str]) -> None:
    """Before a ``-m`` launch: note the keys the command line sweeps (``seed=0,1``,
    ``range(...)``, ``glob(...)``), so each job's lines name only what tells it apart.
    An environment variable: the launchers' worker processes inherit it."""
    try:
        parsed = OverridesParser.create().parse_overrides([o for o in overrides if "=" in o])
    except OverrideParseException:  # Hydra reports it to the user; the lines show all keys
        parsed = []
    swept = [o.key_or_group for o in parsed if o.is_sweep_override()]
    os.environ[SWEPT_KEYS_ENV] = ",".join(swept)


def sweep_job_tag() -> str | None:
    """``job N (key=value,...)`` inside a Hydra multirun job, with the swept keys' values
    (all the job's overrides where those are unknown); None anywhere else."""
    if not HydraConfig.initialized():
        return None
    hydra = HydraConfig.get()
    if hydra.mode != RunMode.MULTIRUN:
        return None
    swept = set(filter(None, os.environ.get(SWEPT_KEYS_ENV, "").split(",")))
    swept |= set(hydra.sweeper.get("params") or {})  # a sweeper's own (Optuna's) search space
    task = list(hydra.overrides.task)
    shown = [o for o in task if o.lstrip("+~").split("=")[0] in swept] or task
    return f"job {hydra.job.num}" + (f" ({','.join(shown)})" if shown else "")


class _WholeLines(io.TextIOBase):
    """tqdm's redraws (``\\r`` + text) to ``stream`` as lines; bare ``\\r``/``\\n`` dropped."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text: str) -> int:
        line = text.replace("\r", "").strip()
        if line:
            self._stream.write(line + "\n")
            self._stream.flush()
        return len(text)

    def flush(self) -> None:
        self._stream.flush()


class _SweepLines(tqdm):
    """A new postfix waits for the next timed line: no line per postfix."""

    def set_postfix_str(self, s: str = "", refresh: bool = True) -> None:
        super().set_postfix_str(s, refresh=False)


def progress(iterable=None, *, desc: str, **kwargs) -> tqdm:
    """``tqdm(iterable, desc=desc, **kwargs)``, in whole lines inside a sweep's job."""
    tag = sweep_job_tag()
    if tag is None:
        return tqdm(iterable, desc=desc, **kwargs)
    return _SweepLines(
        iterable,
        desc=f"{tag} {desc}",
        file=_WholeLines(sys.stderr),
        mininterval=SWEEP_LINE_SECONDS,
        miniters=1,  # else tqdm's monitor thread redraws every maxinterval (10 s)
        bar_format=SWEEP_LINE_FORMAT,
        **kwargs,
    )
