"""Typed configs of ``rlctl analyze``, ``rlctl discretize`` and ``rlctl export-c``."""

from __future__ import annotations

from dataclasses import dataclass, field

from rlctl.schema.checks import check_known_and_finite, require
from rlctl.schema.control import ControlSpec, SafeguardSpec, validate_control, validate_safeguards
from rlctl.schema.env import EnvSpec, validate_env
from rlctl.schema.grid import GridSpec


@dataclass
class ChecksSpec:
    """YAML group ``checks``: thresholds of the consistency checks."""

    symmetry_heading_deg: float = 10.0
    """Symmetry: flag a cell whose mirrored heading differs by more than this (deg)."""
    symmetry_speed: float = 10.0
    """Symmetry: flag a cell whose mirrored speed differs by more than this (m/s)."""
    jump_heading_deg: float = 90.0
    """Discontinuity: flag a heading jump to a neighbouring cell above this (deg)."""
    jump_speed_fraction: float = 0.5
    """Discontinuity: flag a speed jump above this fraction of v_max - v_min."""
    min_closing: float = 1.0
    """Goal progress: a command closing slower than this (m/s) makes no progress..."""
    min_distance: float = 1500.0
    """...checked beyond this distance from the set position (m)."""


@dataclass
class AnalyzeConfig:
    """``rlctl analyze``: one policy or controller checked over every cell of a grid."""

    policy: str | None = None
    """A policy file, a training run directory, or a grid file from ``rlctl discretize``."""
    controller: str | None = None
    """Or a built-in controller (e.g. ``proportional``), analysed with ``env`` physics."""
    grid: GridSpec = field(default_factory=GridSpec)
    checks: ChecksSpec = field(default_factory=ChecksSpec)
    slices: list[float] = field(default_factory=lambda: [0.0])
    """Drone headings (deg, relative to the swarm) drawn as PNG charts."""
    certificate: str | None = None
    """A ``certificate.pt`` from ``rlctl certify`` on the same grid: its verdicts become
    layers of ``analysis.rrd`` beside the maps (proven green, refuted red, unknown grey)."""
    env: EnvSpec = field(default_factory=EnvSpec)
    control: ControlSpec = field(default_factory=ControlSpec)
    safeguards: SafeguardSpec = field(default_factory=SafeguardSpec)


@dataclass
class DiscretizeConfig:
    """``rlctl discretize``: a trained policy's own actions tabulated on a grid."""

    policy: str | None = None
    """The trained policy file or run directory to discretize."""
    grid: GridSpec = field(default_factory=GridSpec)
    out: str | None = None
    """Grid file to write (default: ``grid.pt`` in the run directory)."""


@dataclass
class ExportCConfig:
    """``rlctl export-c``: a grid file as a C header with its lookup function."""

    grid: str | None = None
    """Grid file from ``rlctl discretize``."""
    out: str | None = None
    """Header to write (default: ``rlctl_grid.h`` in the run directory)."""
    prefix: str = "rlctl_grid"
    """C identifier prefix of the array and the lookup function."""


def validate_analyze(cfg: AnalyzeConfig) -> None:
    """One of policy/controller; valid grid, physics, cone, thresholds; slices in [-180, 180]."""
    check_known_and_finite(cfg)
    given = [k for k in ("policy", "controller") if getattr(cfg, k) is not None]
    require(
        len(given) == 1,
        "policy/controller",
        {k: getattr(cfg, k) for k in ("policy", "controller")},
        "exactly one of policy=PATH or controller=NAME",
    )
    cfg.grid.validate()
    validate_env(cfg.env)
    validate_control(cfg.control)
    validate_safeguards(cfg.safeguards)
    for key in ("symmetry_heading_deg", "symmetry_speed", "jump_heading_deg"):
        require(getattr(cfg.checks, key) > 0, f"checks.{key}", getattr(cfg.checks, key), "> 0")
    require(
        0 < cfg.checks.jump_speed_fraction <= 1,
        "checks.jump_speed_fraction",
        cfg.checks.jump_speed_fraction,
        "in (0, 1]",
    )
    for theta in cfg.slices:
        require(-180 <= theta <= 180, "slices", theta, "headings in [-180, 180] degrees")


def validate_discretize(cfg: DiscretizeConfig) -> None:
    """A policy to discretize and a valid grid."""
    check_known_and_finite(cfg)
    require(cfg.policy is not None, "policy", cfg.policy, "a policy file or run directory")
    cfg.grid.validate()


def validate_export_c(cfg: ExportCConfig) -> None:
    """A grid file and a ``prefix`` that is a C identifier."""
    check_known_and_finite(cfg)
    require(cfg.grid is not None, "grid", cfg.grid, "a grid file from rlctl discretize")
    require(cfg.prefix.isidentifier(), "prefix", cfg.prefix, "a C identifier")
