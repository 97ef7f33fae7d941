"""Typed configs of ``rlctl analyze``, ``rlctl discretize`` and ``rlctl export-c``."""

from __future__ import annotations

from dataclasses import dataclass, field

from rlctl.analysis.consistency import ChecksSpec
from rlctl.analysis.grid import GridSpec
from rlctl.config import EnvSpec, _require, validate_env
from rlctl.controllers.baselines import ControlSpec
from rlctl.controllers.safeguards import SafeguardSpec


@dataclass
class AnalyzeConfig:
    policy: str | None = None
    """A policy file, a training run directory, or a grid file from ``rlctl discretize``."""
    controller: str | None = None
    """Or a built-in controller (e.g. ``proportional``), analysed with ``env`` physics."""
    grid: GridSpec = field(default_factory=GridSpec)
    checks: ChecksSpec = field(default_factory=ChecksSpec)
    slices: list[float] = field(default_factory=lambda: [0.0])
    """Drone headings (deg, relative to the swarm) drawn as PNG charts."""
    env: EnvSpec = field(default_factory=EnvSpec)
    control: ControlSpec = field(default_factory=ControlSpec)
    safeguards: SafeguardSpec = field(default_factory=SafeguardSpec)


@dataclass
class DiscretizeConfig:
    policy: str | None = None
    """The trained policy file or run directory to discretize."""
    grid: GridSpec = field(default_factory=GridSpec)
    out: str | None = None
    """Grid file to write (default: ``grid.pt`` in the run directory)."""


@dataclass
class ExportCConfig:
    grid: str | None = None
    """Grid file from ``rlctl discretize``."""
    out: str | None = None
    """Header to write (default: ``rlctl_grid.h`` in the run directory)."""
    prefix: str = "rlctl_grid"
    """C identifier prefix of the array and the lookup function."""


def validate_analyze(cfg: AnalyzeConfig) -> None:
    given = [k for k in ("policy", "controller") if getattr(cfg, k) is not None]
    _require(
        len(given) == 1,
        "policy/controller",
        {k: getattr(cfg, k) for k in ("policy", "controller")},
        "exactly one of policy=PATH or controller=NAME",
    )
    cfg.grid.validate()
    validate_env(cfg.env)
    for key in ("symmetry_heading_deg", "symmetry_speed", "jump_heading_deg"):
        _require(getattr(cfg.checks, key) > 0, f"checks.{key}", getattr(cfg.checks, key), "> 0")
    _require(
        0 < cfg.checks.jump_speed_fraction <= 1,
        "checks.jump_speed_fraction",
        cfg.checks.jump_speed_fraction,
        "in (0, 1]",
    )
    for theta in cfg.slices:
        _require(-180 <= theta <= 180, "slices", theta, "headings in [-180, 180] degrees")


def validate_discretize(cfg: DiscretizeConfig) -> None:
    _require(cfg.policy is not None, "policy", cfg.policy, "a policy file or run directory")
    cfg.grid.validate()


def validate_export_c(cfg: ExportCConfig) -> None:
    _require(cfg.grid is not None, "grid", cfg.grid, "a grid file from rlctl discretize")
    _require(cfg.prefix.isidentifier(), "prefix", cfg.prefix, "a C identifier")
