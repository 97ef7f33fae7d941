"""``control`` (the hand-written laws), ``safeguards`` and ``optimal``: controller settings."""

from __future__ import annotations

import math
from dataclasses import dataclass

from rlctl.schema.checks import require

CONE_SLACK = 1e-3
"""Radians a heading may exceed the compliant cone before the direction rule acts (rounding)."""


@dataclass
class ControlSpec:
    """YAML group ``control``: parameters of the hand-written controllers."""

    gain: float = 0.3
    """PROPORTIONAL gain gamma (1/s): desired velocity = v_set + gamma * (set - drone).
    Tuned on the training scenario (experiments/results/baselines.md); the supervisor's
    PROPORTIONAL zones fly it too, the safeguards their own ``safeguards.gain``."""
    cone_margin: float = 10.0
    """The compliant cone is |heading| <= 90 - cone_margin degrees from the swarm's:
    PROPORTIONAL never commands beyond it, and the direction safeguard acts beyond it."""
    pursuit_lookahead: float = 10.0
    """PURSUIT aims this many seconds ahead of the set position along its velocity (s)."""
    pursuit_gain: float = 0.02
    """PURSUIT speed = the set point's speed - pursuit_gain * along-track offset (1/s)."""


@dataclass
class SafeguardSpec:
    """YAML group ``safeguards``: which rules are on and their thresholds."""

    direction: bool = True
    """When the heading or the command leaves the compliant cone, PROPORTIONAL flies until
    both are back inside."""
    speed: bool = True
    """v_min while the drone is ahead of its set position, v_max behind, PROPORTIONAL's
    speed within ``speed_band`` of it."""
    convergence: bool = True
    """PROPORTIONAL flies within ``handoff_distance`` and whenever a command would close
    slower than ``progress_ratio`` x PROPORTIONAL's."""
    speed_band: float = 500.0
    """Half-width of the along-track band where PROPORTIONAL sets the speed (m)."""
    handoff_distance: float = 1500.0
    """PROPORTIONAL flies the final approach inside this distance (m)."""
    progress_ratio: float = 0.5
    """Minimum closing speed of a command, as a fraction of PROPORTIONAL's."""
    gain: float = 0.01
    """Gain (1/s) of the PROPORTIONAL the rules hand over to. Not the baseline's tuned
    ``control.gain``: at 0.3 PROPORTIONAL closes at full effort, so the convergence rule
    would demand half of the maximum closing rate at every step; a heading-only policy
    trained so flew its own heading on 52 % of catch-up steps and learned a 169-zigzag
    jitter (68 m/s on spawn_ahead, vs ~100 at 0.01: experiments/results/baselines.md)."""
    handoff_gain: float | None = None
    """Gain (1/s) of the PROPORTIONAL that flies inside ``handoff_distance`` (null: ``gain``,
    as the shipped policies were trained). At 0.01 a 5 m join takes up to 572 s from 1.5 km
    (close_up); at the tuned 0.3, 43 s (experiments/results/closeup.md)."""


@dataclass
class OptimalSpec:
    """YAML key ``optimal``: the sampling MPC (a member of the ``reference``)."""

    candidates: int = 32
    """Plans sampled per episode and step (two-segment headings and speeds)."""
    horizon: int = 15
    """Control steps looked ahead. 15 beats 30 in tight turns (turning, 64 episodes: 117.8
    vs 105.8 m/s) and ties elsewhere (spawn_ahead 128.8 both), at half the cost."""
    max_heading: float = 89.5
    """Largest |heading| relative to the swarm a plan may command (deg)."""
    coarse_substeps: int = 1
    """Sub-steps per control step of the rollout model on a scenario whose join distance is
    at least a control step's travel (v_max * dt); the env's own count on a tighter one
    (close_up's 5 m). 1: a fifth of the dynamics' ops; the reference's means moved by at
    most 0.3 m/s (experiments/results/mpc_rollout_model.md). The env's count: exact."""


def validate_control(control: ControlSpec) -> None:
    """A cone margin in (0, 90) degrees and a positive gain."""
    slack = math.degrees(CONE_SLACK)  # the direction rule's rounding allowance
    require(
        slack < control.cone_margin < 90,
        "control.cone_margin",
        control.cone_margin,
        f"in ({slack:.3g}, 90) degrees",
    )
    require(control.gain > 0, "control.gain", control.gain, "> 0")


def validate_safeguards(spec: SafeguardSpec) -> None:
    """The domain of the joining guarantee: every step closes at least a positive fraction
    of a positive-gain PROPORTIONAL's rate; bands and distances are not negative."""
    require(spec.gain > 0, "safeguards.gain", spec.gain, "> 0")
    handoff = spec.handoff_gain
    require(handoff is None or handoff > 0, "safeguards.handoff_gain", handoff, "null or > 0")
    require(
        0 < spec.progress_ratio <= 1,
        "safeguards.progress_ratio",
        spec.progress_ratio,
        "in (0, 1] (0 would let a command close at no rate at all)",
    )
    for key in ("speed_band", "handoff_distance"):
        require(getattr(spec, key) >= 0, f"safeguards.{key}", getattr(spec, key), ">= 0 m")


def validate_optimal(optimal: OptimalSpec) -> None:
    """At least 2 candidates and 2 horizon steps, a sub-step, ``max_heading`` in (0, 90] deg."""
    for key in ("candidates", "horizon"):
        value = getattr(optimal, key)
        require(value >= 2, f"optimal.{key}", value, ">= 2")
    require(
        optimal.coarse_substeps >= 1, "optimal.coarse_substeps", optimal.coarse_substeps, ">= 1"
    )
    require(
        0 < optimal.max_heading <= 90,
        "optimal.max_heading",
        optimal.max_heading,
        "in (0, 90] degrees",
    )
