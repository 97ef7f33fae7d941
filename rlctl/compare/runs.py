"""Find run directories, read what they measured, and group them by what differs.

A run directory is one Hydra job: ``.hydra/config.yaml`` plus its evaluation
(``eval/metrics.csv`` for ``rlctl train``, ``metrics.csv`` for ``rlctl eval``). Runs are
grouped by the config keys whose values differ between runs, seeds and launch-only keys
aside; a group ``name`` key (``variant.name``, ``algo.name``) stands for the keys of its
group that it determines, so a label reads ``variant=heading_safeguards``.
"""

from __future__ import annotations

import csv
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path

from omegaconf import OmegaConf

from rlctl.evaluate.metrics import ATTRIBUTION_COLUMNS, EPISODE_COLUMNS
from rlctl.evaluate.report import CSV_COLUMNS

IGNORED = ("seed", "resume", "progress", "policy", "grid")
"""Keys that say how or which repetition was launched, not what was compared."""
ENV_PREFIXES = ("env.", "scenario.")
NOT_PHYSICS = ("env.num_envs", "env.compile")


class CompareError(ValueError):
    """Run directories that cannot be compared, and why."""


@dataclass
class Run:
    """One run directory: its flattened config (``a.b`` keys), metrics and training rows.

    ``id`` is the path relative to the sweep directory (else the directory name). Rows keep the
    CSV text values; ``train_rows`` (train.csv) is empty for an ``rlctl eval`` run.
    """

    path: Path
    id: str
    config: dict
    metrics: list[dict]
    train_rows: list[dict] = field(default_factory=list)
    overridden: set[str] = field(default_factory=set)
    """Keys set on its command line: a group label keeps them beside ``experiment``."""

    @property
    def wall_time(self) -> float | None:
        """Training wall time (s) from train.csv's last row; None without one."""
        if not self.train_rows or not self.train_rows[-1].get("wall_time"):
            return None
        return float(self.train_rows[-1]["wall_time"])


def _flatten(tree, prefix="") -> dict:
    out = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_flatten(value, name + "."))
        else:
            out[name] = tuple(value) if isinstance(value, list) else value
    return out


EXPERIMENT = "experiment"
"""The ``experiment=NAME`` a run was launched with (from its overrides): a config group,
so not in config.yaml; it names a group for the keys it determines."""


def _overrides(path: Path) -> dict[str, str]:
    """The run's command-line ``key=value`` overrides (``.hydra/overrides.yaml``)."""
    file = path / ".hydra" / "overrides.yaml"
    if not file.exists():
        return {}
    items = OmegaConf.to_container(OmegaConf.load(file)) or []
    pairs = (str(item).partition("=") for item in items)
    return {key.lstrip("+~"): value for key, _, value in pairs}


def _is_run(path: Path) -> bool:
    return (path / ".hydra" / "config.yaml").exists()


def load_run(path: Path, root: Path | None) -> Run:
    """Read one run directory; ``root`` is the sweep directory its ``id`` is relative to.

    Raises ``CompareError`` when it holds no metrics.csv (a failed or unfinished job).
    """
    config = _flatten(OmegaConf.to_container(OmegaConf.load(path / ".hydra" / "config.yaml")))
    overrides = _overrides(path)
    if EXPERIMENT in overrides:
        config[EXPERIMENT] = overrides[EXPERIMENT]
    metrics_file = next(
        (p for p in (path / "eval" / "metrics.csv", path / "metrics.csv") if p.exists()), None
    )
    if metrics_file is None:
        raise CompareError(
            f"{path}: a run directory without eval/metrics.csv or metrics.csv "
            "(did it finish? see its FAILED file or log)"
        )
    train_rows = []
    if (path / "train.csv").exists():
        with open(path / "train.csv", newline="") as f:
            train_rows = list(csv.DictReader(f))
    run_id = str(path.relative_to(root)) if root and path != root else path.name
    metrics = checked_metrics(metrics_file, config)
    return Run(path, run_id, config, metrics, train_rows, set(overrides))


NUMERIC = ("approach_speed", "final_distance", "zigzags", "steps", "direction_violations")


def checked_metrics(path: Path, config: dict) -> list[dict]:
    """``metrics.csv`` rows, refused unless whole: its header, every row complete and numeric,
    the same number of episodes for every (scenario, controller), the number the run asked."""
    try:
        with open(path, newline="") as f:
            reader = csv.DictReader(f)
            header, rows = reader.fieldnames, list(reader)
    except (OSError, UnicodeDecodeError, csv.Error) as err:
        raise CompareError(f"{path}: unreadable ({err})") from None
    newer = [
        *ATTRIBUTION_COLUMNS,
        *EPISODE_COLUMNS,
        "out_of_grid",
        "flown_by",
    ]  # older runs lack them and still compare
    missing = [c for c in CSV_COLUMNS if c not in newer and c not in (header or [])]
    if missing:
        raise CompareError(f"{path}: not a metrics.csv of rlctl (no column {missing[0]!r})")
    for i, row in enumerate(rows, start=2):
        try:
            [float(row[k]) for k in NUMERIC]
            ok = None not in row and None not in row.values()  # no missing or extra field
            ok = ok and row["compliant"] in ("0", "1") and row["success"] in ("0", "1")
            if ok and row["success"] == "1":
                float(row["time_to_join"])
            if ok and row.get("own_share"):  # empty: a controller without attribution
                float(row["own_share"])
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise CompareError(f"{path}: line {i} is incomplete or damaged")
    counts = Counter((r["scenario"], r["controller"]) for r in rows)
    expected = config.get("eval.final_episodes", config.get("episodes"))
    if (
        not counts
        or len(set(counts.values())) > 1
        or (expected and expected not in counts.values())
    ):
        raise CompareError(
            f"{path}: episodes per scenario x controller {dict(counts)}, expected {expected}"
        )
    return rows


def discover(paths: list[Path]) -> tuple[list[Run], list[str]]:
    """Runs under each path (a run directory or a sweep directory); skipped jobs and why."""
    runs, skipped = [], []
    for path in paths:
        path = Path(path)
        if not path.is_dir():
            what = "a file, not a run or sweep directory" if path.exists() else "no such directory"
            raise CompareError(f"{path}: {what}")
        if _is_run(path):
            runs.append(load_run(path, None))
            continue
        jobs = sorted(p.parent.parent for p in path.glob("*/.hydra/config.yaml"))
        if not jobs:
            raise CompareError(f"{path}: no run directories in it (no */.hydra/config.yaml)")
        for job in jobs:
            try:
                runs.append(load_run(job, path))
            except CompareError as err:
                skipped.append(str(err))
    if not runs:
        raise CompareError("no comparable runs: " + "; ".join(skipped))
    return runs, skipped


def differing_keys(runs: list[Run]) -> list[str]:
    """Config keys whose values differ between runs (last part in ``IGNORED`` aside)."""
    keys = sorted(set().union(*(r.config for r in runs)))
    return [
        k
        for k in keys
        if k.split(".")[-1] not in IGNORED and len({repr(r.config.get(k)) for r in runs}) > 1
    ]


def environment_mismatch(runs: list[Run]) -> list[str]:
    """Physics or scenario keys that differ between runs: their numbers do not compare."""
    return [
        k
        for k in differing_keys(runs)
        if k.startswith(ENV_PREFIXES) and not k.startswith(NOT_PHYSICS)
    ]


def _collapse(keys: list[str], runs: list[Run]) -> list[str]:
    """Drop ``p.x`` when ``p.name`` differs and determines it across the runs; drop any key
    the ``experiment`` determines, so a group reads ``experiment=sac_full_action``."""
    kept = list(keys)
    if EXPERIMENT in kept:
        by_experiment = defaultdict(list)
        for r in runs:
            by_experiment[r.config.get(EXPERIMENT)].append(r)

        def determined(key: str) -> bool:
            if any(key in r.overridden for r in runs):  # set by hand, not by the experiment
                return False
            return all(
                len({repr(r.config.get(key)) for r in members}) == 1
                for members in by_experiment.values()
            )

        kept = [k for k in kept if k == EXPERIMENT or not determined(k)]
    for name_key in [k for k in keys if k.endswith(".name")]:
        prefix = name_key[: -len("name")]
        implied = [k for k in kept if k.startswith(prefix) and k != name_key]
        by_name = defaultdict(set)
        for r in runs:
            by_name[r.config.get(name_key)].add(tuple(repr(r.config.get(k)) for k in implied))
        if all(len(v) == 1 for v in by_name.values()):
            kept = [k for k in kept if k not in implied]
    return kept


def group_runs(runs: list[Run]) -> tuple[list[str], dict[str, list[Run]]]:
    """(label keys, {label: runs}); one group per distinct value of the differing keys."""
    keys = _collapse(differing_keys(runs), runs)
    groups: dict[str, list[Run]] = defaultdict(list)
    for run in runs:
        parts = [
            f"{k[: -len('.name')] if k.endswith('.name') else k}={run.config.get(k)}" for k in keys
        ]
        groups[", ".join(parts) or "all runs"].append(run)
    return keys, dict(groups)
