"""Safeguards: rules that guarantee joining and the direction constraint whatever a policy says.

The paper's two rules, plus one of ours that the guarantee needs:

- **direction**: when the drone's heading or the command leaves the compliant cone
  (|heading| <= 90 deg - ``control.cone_margin``), PROPORTIONAL (at ``safeguards.gain``)
  overrides until both are
  back inside;
- **speed**: minimum speed when the drone is ahead of its set position, maximum when it is
  behind, PROPORTIONAL's speed inside a band of ``speed_band`` metres around it (a pure
  bang-bang speed could never match the swarm's speed, which joining requires);
- **convergence** (ours): PROPORTIONAL takes over within ``handoff_distance`` of the set
  position (at ``safeguards.handoff_gain`` if set), and whenever the commanded velocity
  would close on it slower than ``progress_ratio`` x PROPORTIONAL's. Without it a random
  heading can drift sideways for ever; with it every step closes at least a fixed
  fraction of PROPORTIONAL's rate.

Stateless (a pure function of the observation and the command), so the same function serves
the controller wrapper and the env transform.
"""

from __future__ import annotations

import math
from dataclasses import replace

import torch
from tensordict.nn import TensorDictSequential
from torch import nn

from rlctl.controllers.baselines import proportional_command
from rlctl.controllers.keyed import KeyedModule
from rlctl.schema.control import CONE_SLACK, ControlSpec, SafeguardSpec
from rlctl.sim.physics import (
    FlightLimits,
    closing_speed,
    compliant_cone,
    denormalize_action,
    normalize_command,
    relative_velocity,
    wrap_angle,
)

SAFEGUARD_FLAGS = ["safeguard_direction", "safeguard_speed", "safeguard_convergence"]
"""Keys of the per-step flags: which rule changed the command."""


def apply_safeguards(
    rel_pos: torch.Tensor,
    rel_heading: torch.Tensor,
    set_velocity: torch.Tensor,
    cmd_heading: torch.Tensor,
    cmd_speed: torch.Tensor,
    limits: FlightLimits,
    control: ControlSpec,
    spec: SafeguardSpec,
):
    """Return the safe (heading, speed) command and the flags of the rules that acted.

    The PROPORTIONAL they hand over to flies at ``spec.gain``, not the baseline's tuned
    ``control.gain``: a near-bang-bang fallback would take over most steps (see SafeguardSpec).
    """
    fallback = replace(control, gain=spec.gain)
    prop_heading, prop_speed = proportional_command(rel_pos, set_velocity, limits, fallback)
    distance = rel_pos.norm(dim=-1)
    near = distance < spec.handoff_distance
    if spec.handoff_gain is not None:  # the final approach at its own gain
        final = replace(control, gain=spec.handoff_gain)
        final_heading, final_speed = proportional_command(rel_pos, set_velocity, limits, final)
        prop_heading = torch.where(near, final_heading, prop_heading)
        prop_speed = torch.where(near, final_speed, prop_speed)
    heading, speed = wrap_angle(cmd_heading), cmd_speed
    no = torch.zeros_like(cmd_speed, dtype=torch.bool)
    speed_flag = direction_flag = convergence_flag = no
    if spec.speed:
        x = rel_pos[..., 0]
        banded = torch.where(x > spec.speed_band, limits.v_min, limits.v_max)
        banded = torch.where(x.abs() <= spec.speed_band, prop_speed, banded)
        speed_flag = (banded - speed).abs() > 1e-3
        speed = banded
    if spec.direction:
        cone = compliant_cone(math.radians(control.cone_margin)) + CONE_SLACK
        direction_flag = (rel_heading.abs() > cone) | (heading.abs() > cone)
    if spec.convergence:
        own = relative_velocity(heading, speed, limits.swarm_speed)
        closing = closing_speed(rel_pos, own, distance)
        fallback_velocity = relative_velocity(prop_heading, prop_speed, limits.swarm_speed)
        prop_closing = closing_speed(rel_pos, fallback_velocity, distance)
        slow = closing < spec.progress_ratio * prop_closing
        convergence_flag = (slow | near) & ~direction_flag
    override = direction_flag | convergence_flag
    heading = torch.where(override, prop_heading, heading)
    speed = torch.where(override, prop_speed, speed)
    return heading, speed, (direction_flag, speed_flag & ~override, convergence_flag)


class Safeguarded(nn.Module):
    """Filter a normalized action through the safeguards; also returns the three flags."""

    def __init__(self, limits: FlightLimits, control: ControlSpec, spec: SafeguardSpec):
        super().__init__()
        self.limits, self.control, self.spec = limits, control, spec

    def forward(self, action, rel_pos, rel_heading, set_velocity):
        """(normalized safe action, then the flags in ``SAFEGUARD_FLAGS`` order)."""
        cmd_heading, cmd_speed = denormalize_action(action, self.limits)
        heading, speed, flags = apply_safeguards(
            rel_pos,
            rel_heading,
            set_velocity,
            cmd_heading,
            cmd_speed,
            self.limits,
            self.control,
            self.spec,
        )
        return (normalize_command(heading, speed, self.limits), *flags)


def safeguard_module(
    limits: FlightLimits, control: ControlSpec, spec: SafeguardSpec
) -> KeyedModule:
    """``Safeguarded`` on TensorDict keys: rewrites ``action`` and writes the flags."""
    return KeyedModule(
        Safeguarded(limits, control, spec),
        in_keys=["action", "rel_pos", "rel_heading", "set_velocity"],
        out_keys=["action", *SAFEGUARD_FLAGS],
    )


def with_safeguards(policy, limits, control, spec) -> TensorDictSequential:
    """Wrap any TensorDict policy that writes ``action`` in the safeguards."""
    return TensorDictSequential(policy, safeguard_module(limits, control, spec))
