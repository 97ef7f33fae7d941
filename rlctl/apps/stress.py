"""``rlctl stress``: every controller flown at each level of each disturbance, one run.

Each level is ``rlctl eval`` with one ``env`` key changed, flown on the same episodes, its
``metrics.csv`` kept in ``levels/<key>=<value>/``. A level is flown once per distinct
config (the nominal level that opens every table is flown once), and a level whose
directory already holds its finished metrics for the same config is read back, not flown
again: an interrupted stress run, started again in its run directory, finishes with the
same files it would have written in one go.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from omegaconf import OmegaConf

from rlctl.apps.sweep import DONE, record_success
from rlctl.evaluate.job import check_eval
from rlctl.evaluate.report import read_metrics_csv, write_metrics_csv
from rlctl.evaluate.runner import evaluate, open_controllers
from rlctl.evaluate.stress import level_stats, stress_markdown, write_stress_csv
from rlctl.output.atomic import atomic_write_text
from rlctl.output.console import say
from rlctl.output.provenance import provenance
from rlctl.policies.files import file_sha256, policy_path
from rlctl.record.plots import stress_plot
from rlctl.schema.checks import require
from rlctl.schema.eval import EvalConfig
from rlctl.schema.stress import Level, StressConfig, stress_levels

LEVEL_CONFIG = "level.yaml"
"""What a level's metrics were flown with: config, file digests, code (``_run_identity``);
only a level with the same is read back."""


def check_stress(cfg: StressConfig) -> list[Level]:
    """Every level's config, and the controllers and files against it (a policy's own cone
    margin, a trust map's physics), before any work."""
    require(
        cfg.record.episodes == 0, "record.episodes", cfg.record.episodes, "0 (rlctl eval records)"
    )
    levels = stress_levels(cfg)
    checked = set()
    for level in levels:
        text = _level_yaml(level.config)
        if text not in checked:
            check_eval(level.config)
            open_controllers(level.config, level.config.controllers)
            checked.add(text)
    return levels


def _level_yaml(cfg: EvalConfig) -> str:
    """The level's config as YAML, without the keys that do not change a number."""
    return OmegaConf.to_yaml(OmegaConf.structured(replace(cfg, progress=False, workers=0)))


def _run_identity(cfg: StressConfig) -> str:
    """What decides every level's numbers beside its config, the same at every level: the
    content of the files it reads and the code (commit, uncommitted changes, packages)."""
    files = [cfg.policy, cfg.grid, cfg.supervisor.trust_map]
    digests = {str(f): file_sha256(policy_path(Path(f))) for f in files if f and Path(f).exists()}
    made = provenance()
    code = {k: made[k] for k in ("git_commit", "git_dirty", "packages")}
    return OmegaConf.to_yaml({"files": digests, "code": code})


def _fly_level(level: Level, level_dir: Path, run_identity: str, flown: dict[str, Path]):
    """The level's metrics rows: read back if ``level_dir`` (or an identical level flown
    earlier in this run, ``flown``: identity -> directory) holds them, else flown."""
    text = _level_yaml(level.config) + run_identity
    finished = (level_dir / DONE).exists() and (level_dir / LEVEL_CONFIG).exists()
    if not (finished and (level_dir / LEVEL_CONFIG).read_text() == text):
        level_dir.mkdir(parents=True, exist_ok=True)
        (level_dir / DONE).unlink(missing_ok=True)
        if text in flown:
            metrics = (flown[text] / "metrics.csv").read_text()
            atomic_write_text(level_dir / "metrics.csv", metrics)
        else:
            say(f"stress: {level.name}")
            rows, _ = evaluate(level.config)
            write_metrics_csv(level_dir / "metrics.csv", rows)
        atomic_write_text(level_dir / LEVEL_CONFIG, text)
        record_success(level_dir)
    flown.setdefault(text, level_dir)
    return read_metrics_csv(level_dir / "metrics.csv")


def run_stress(cfg: StressConfig, run_dir: Path) -> None:
    """Fly every level; write ``stress.csv``, ``stress.md`` and ``stress.png``."""
    levels = check_stress(cfg)
    for name in (DONE, "stress.csv", "stress.md", "stress.png"):  # another config's, if any
        (run_dir / name).unlink(missing_ok=True)
    flown: dict[str, Path] = {}
    run_identity = _run_identity(cfg)
    stats = []
    for level in levels:
        rows = _fly_level(level, run_dir / "levels" / level.name, run_identity, flown)
        stats += level_stats(level.key, level.label, rows)
    write_stress_csv(run_dir / "stress.csv", stats)
    text = stress_markdown(stats, cfg.episodes)
    atomic_write_text(run_dir / "stress.md", text)
    stress_plot(run_dir / "stress.png", stats)
    say(text)
    say(f"run directory: {run_dir}")
