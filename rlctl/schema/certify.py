"""Typed config of ``rlctl certify``: the properties, their tolerances, the refinement budget."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rlctl.schema.checks import check_known_and_finite, require
from rlctl.schema.grid import GridSpec

PROPERTY_NAMES = (
    "direction",
    "direction_safeguarded",
    "speed",
    "continuity",
    "progress",
    "grid_progress",
    "symmetry",
)
"""What ``properties`` may list (defined in ``rlctl.certify.properties``)."""


UNKNOWN, PROVEN, REFUTED, NOT_APPLICABLE = 0, 1, 2, 3
"""A cell's verdict, as stored in ``certificate.pt`` (int8 per cell and property)."""
STATUS_NAMES = {UNKNOWN: "unknown", PROVEN: "proven", REFUTED: "refuted", NOT_APPLICABLE: "n/a"}
STATUS_COLORS = {
    PROVEN: (46, 160, 67),
    REFUTED: (215, 38, 56),
    UNKNOWN: (150, 150, 150),
    NOT_APPLICABLE: (255, 255, 255),
}
"""How every chart and recording draws a verdict: proven green, refuted red, unknown grey."""


def verdict_rgb(verdicts) -> np.ndarray:
    """A 2-D array of verdicts as an RGB image in ``STATUS_COLORS``."""
    verdicts = np.asarray(verdicts)
    rgb = np.zeros((*verdicts.shape, 3), dtype=np.uint8)
    for value, color in STATUS_COLORS.items():
        rgb[verdicts == value] = color
    return rgb


@dataclass
class Thresholds:
    """Tolerances of the properties (symmetry and progress default to ``rlctl analyze``'s
    ``ChecksSpec`` values)."""

    continuity_heading_deg: float = 20.0
    """Continuity: the heading stays within this of the cell centre's (deg)."""
    continuity_speed: float = 20.0
    """Continuity: the speed stays within this of the cell centre's (m/s, full action)."""
    symmetry_heading_deg: float = 10.0
    """Symmetry: mirrored headings agree within this (deg)."""
    symmetry_speed: float = 10.0
    """Symmetry: mirrored speeds agree within this (m/s, full action)."""
    min_closing: float = 1.0
    """Progress: the command closes on the set position at least this fast (m/s)..."""
    min_distance: float = 1500.0
    """...in every cell entirely beyond this distance from it (m)."""


@dataclass
class RefineSpec:
    """Bisection of undecided cells and the counterexample search."""

    max_depth: int = 8
    """Halvings of a cell at most (2^depth boxes per cell at most)."""
    max_boxes: int = 400000
    """Boxes bounded per round at most: the memory and time budget."""
    samples: int = 4
    """Points tried per undecided box and round (its centre first) for a counterexample."""
    attack_steps: int = 30
    """Projected sign-gradient steps on each box still undecided at the end."""
    seed: int = 0
    """Seed of the sampled points (the certificate is deterministic)."""


@dataclass
class ReachSpec:
    """Closed-loop reachability of the network path (``rlctl.certify.reach``)."""

    steps: int = 10
    """Control steps to prove compliant from each cell (0 = off)."""
    split: int = 1
    """Halvings of each cell's initial box before the reachable sets are propagated."""


@dataclass
class CertifyConfig:
    """``rlctl certify``: which cells of a grid a trained policy is proven or refuted on."""

    policy: str | None = None
    """A policy file or a training run directory."""
    grid: GridSpec = field(default_factory=GridSpec)
    """The domain and its cells (the analysis grid of ``rlctl analyze``)."""
    properties: list[str] = field(default_factory=lambda: list(PROPERTY_NAMES))
    """The properties checked on every cell: proven, refuted or left unknown
    (``rlctl.certify.properties``)."""
    thresholds: Thresholds = field(default_factory=Thresholds)
    refine: RefineSpec = field(default_factory=RefineSpec)
    reach: ReachSpec = field(default_factory=ReachSpec)
    map_properties: list[str] = field(
        default_factory=lambda: ["direction", "continuity", "grid_progress"]
    )
    """``trust_map.pt`` trusts a cell where each of these is proven (or n/a there): the map
    ``supervisor.trust_map`` flies RL on. Speed and symmetry are reports, not requirements."""
    slices: list[float] = field(default_factory=lambda: [0.0, 45.0])
    """Drone headings (deg, relative to the swarm) drawn as PNG maps."""


def validate_certify(cfg: CertifyConfig) -> None:
    """A policy, a valid grid, known properties, positive tolerances, a finite budget."""
    check_known_and_finite(cfg)
    require(cfg.policy is not None, "policy", cfg.policy, "a policy file or run directory")
    cfg.grid.validate()
    require(len(cfg.properties) > 0, "properties", cfg.properties, f"a list of {PROPERTY_NAMES}")
    for name in cfg.properties:
        require(name in PROPERTY_NAMES, "properties", name, f"names from {PROPERTY_NAMES}")
    for name in cfg.map_properties:
        require(name in cfg.properties, "map_properties", name, f"names from {cfg.properties}")
    for key, value in vars(cfg.thresholds).items():
        require(value > 0, f"thresholds.{key}", value, "> 0")
    r = cfg.refine
    require(0 <= r.max_depth <= 24, "refine.max_depth", r.max_depth, "an integer in [0, 24]")
    require(r.max_boxes >= 1, "refine.max_boxes", r.max_boxes, ">= 1")
    require(1 <= r.samples <= 1000, "refine.samples", r.samples, "an integer in [1, 1000]")
    require(0 <= r.attack_steps <= 1000, "refine.attack_steps", r.attack_steps, "in [0, 1000]")
    require(0 <= cfg.reach.steps <= 1000, "reach.steps", cfg.reach.steps, "in [0, 1000]")
    require(0 <= cfg.reach.split <= 12, "reach.split", cfg.reach.split, "in [0, 12]")
    for theta in cfg.slices:
        require(-180 <= theta <= 180, "slices", theta, "headings in [-180, 180] degrees")
