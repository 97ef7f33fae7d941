"""The one place where the flight physics lives.

Everything that needs a limit, a frame change or an analytic bound (dynamics, controllers,
safeguards, checks, the optimal reference) calls these functions instead of re-deriving them.

Frames: the *swarm frame* has +x along the swarm velocity and +y to its left. A relative
heading is the drone heading minus the swarm heading, wrapped to [-pi, pi]. The direction
constraint d_swarm . d_drone >= 0 is ``cos(relative heading) >= 0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch


@dataclass
class FlightLimits:
    """Physical parameters shared by the simulator and every controller.

    The YAML group ``env`` (``rlctl.schema.env.EnvSpec``) extends this class, so each limit
    and its default is stated here only.
    """

    swarm_speed: float = 140.0
    """V_s, the swarm's speed along its path (m/s)."""
    v_min: float = 70.0
    """The drone's slowest airspeed (m/s): a fixed wing cannot hover or back."""
    v_max: float = 200.0
    """The drone's fastest airspeed (m/s)."""
    a_max: float = 10.0
    """Largest change of speed per second (m/s^2)."""
    a_lat_max: float = 30.0
    """Largest lateral acceleration (m/s^2): turn rate a_lat_max / v at speed v."""
    dt: float = 1.0
    """Control step (s): one command per step."""
    substeps: int = 5
    """Integration sub-steps per control step; at least what the direction guarantee needs
    (the validator names the bound)."""

    @property
    def max_turn_rate(self) -> float:
        """Turn rate bound at the slowest speed (rad/s): a_lat / v is largest at v_min."""
        return self.a_lat_max / self.v_min


def wrap_angle(angle: torch.Tensor) -> torch.Tensor:
    """Wrap angles to [-pi, pi).

    Written with ``floor`` rather than ``torch.remainder``: the same map, but inductor
    vectorizes it at a third of the cost, and the simulator wraps at every sub-step.
    """
    return angle - (2 * math.pi) * torch.floor((angle + math.pi) / (2 * math.pi))


def rotate(vec: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """Rotate 2-D vectors ``[..., 2]`` counter-clockwise by ``angle`` ``[...]``."""
    c, s = torch.cos(angle), torch.sin(angle)
    x, y = vec[..., 0], vec[..., 1]
    return torch.stack((c * x - s * y, s * x + c * y), dim=-1)


def relative_velocity(
    rel_heading: torch.Tensor, speed: torch.Tensor, swarm_speed: float
) -> torch.Tensor:
    """Drone velocity relative to the swarm, in the swarm frame: w = v d_drone - Vs e_x."""
    return torch.stack(
        (speed * torch.cos(rel_heading) - swarm_speed, speed * torch.sin(rel_heading)), dim=-1
    )


def closing_speed(
    rel_pos: torch.Tensor, rel_vel: torch.Tensor, distance: torch.Tensor | None = None
) -> torch.Tensor:
    """Rate at which the distance to the set point shrinks (m/s, positive = closing).

    ``rel_pos`` is the drone position minus the set position in the swarm frame;
    ``distance``: ``rel_pos.norm(dim=-1)`` where the caller has it already (the costliest
    op of a safeguard step); exactly that, as ``hypot`` rounds differently in some rows.
    """
    dist = (rel_pos.norm(dim=-1) if distance is None else distance).clamp_min(1e-6)
    return -(rel_pos * rel_vel).sum(-1) / dist


def compliant_cone(margin: float) -> float:
    """Largest |relative heading| a controller may command with a safety ``margin`` (rad)."""
    return math.pi / 2 - margin


def step_limits(
    heading: torch.Tensor,
    speed: torch.Tensor,
    target_heading: torch.Tensor,
    target_speed: torch.Tensor,
    limits: FlightLimits,
    h: float,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """One physics sub-step of length ``h``: move heading and speed toward their targets.

    Longitudinal acceleration is bounded by a_max, lateral acceleration v * turn_rate by
    a_lat_max (at the larger of the two speeds of the sub-step), and the speed stays within
    [v_min, v_max]. Returns the new heading, the new speed and the heading change.
    """
    dv = (target_speed - speed).clamp(-limits.a_max * h, limits.a_max * h)
    new_speed = (speed + dv).clamp(limits.v_min, limits.v_max)
    max_turn = (limits.a_lat_max * h) / torch.maximum(speed, new_speed)
    turn = torch.clamp(wrap_angle(target_heading - heading), min=-max_turn, max=max_turn)
    return heading + turn, new_speed, turn


def integrate(
    x: torch.Tensor,
    y: torch.Tensor,
    heading: torch.Tensor,
    speed: torch.Tensor,
    swarm_heading: torch.Tensor,
    swarm_rate: torch.Tensor,
    cmd_rel_heading: torch.Tensor,
    cmd_speed: torch.Tensor,
    limits: FlightLimits,
):
    """Fly one control step of ``limits.substeps`` sub-steps under a constant command.

    The command heading is relative to the swarm, whose heading turns at ``swarm_rate``
    (constant over the step). Returns the drone's new (x, y, heading, speed) and whether the
    direction constraint cos(heading - swarm heading) >= 0 broke at any sub-step.
    """
    h = limits.dt / limits.substeps
    violation = torch.zeros_like(speed, dtype=torch.bool)
    for k in range(1, limits.substeps + 1):
        sw = swarm_heading + swarm_rate * (k * h)
        new_heading, new_speed, turn = step_limits(
            heading, speed, sw + cmd_rel_heading, cmd_speed, limits, h
        )
        mid = heading + 0.5 * turn
        ds = (0.5 * h) * (speed + new_speed)
        x = x + ds * torch.cos(mid)
        y = y + ds * torch.sin(mid)
        heading, speed = new_heading, new_speed
        violation |= wrap_angle(heading - sw).abs() > math.pi / 2
    return x, y, heading, speed, violation


def advance_swarm(
    x: torch.Tensor,
    y: torch.Tensor,
    heading: torch.Tensor,
    rate: torch.Tensor,
    speed: float | torch.Tensor,
    dt: float | torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Exact motion along an arc of constant turn ``rate`` for ``dt`` seconds: (x, y, heading)."""
    # chord = speed * dt * sinc(rate dt / 2) along the mean heading: exact and safe at rate=0.
    half = 0.5 * rate * dt
    chord = speed * dt * torch.sinc(half / math.pi)
    mean = heading + half
    return x + chord * torch.cos(mean), y + chord * torch.sin(mean), heading + rate * dt


# --- The domain where the safeguard guarantee holds --------------------------------------


def set_point_speeds(swarm_speed: float, radius: float, offset_max: float) -> tuple[float, float]:
    """Slowest and fastest set point of a formation on a swarm turn of ``radius`` (m/s).

    Offsets lie in [-B, B]^2 (swarm frame). In a turn the formation rotates rigidly at
    V_s / R about the turn centre, so the set point at (a, b) rides a circle of radius
    sqrt(a^2 + (R -+ b)^2): from V_s (R - B) / R on the inside to V_s sqrt(B^2 + (R + B)^2) / R
    on the outside.
    """
    rate = swarm_speed / radius
    return rate * max(radius - offset_max, 0.0), rate * math.hypot(offset_max, radius + offset_max)


def min_turn_radius(limits: FlightLimits, offset_max: float) -> tuple[float, str]:
    """Tightest swarm turn radius inside the guarantee's domain, and which bound sets it.

    Three conditions, each necessary: (1) the drone turns slowest at v_max
    (a_lat_max / v_max), and must still turn as fast as the swarm, V_s / R; (2) the outer
    set point must move at most v_max; (3) the inner one at least v_min. (2) solves
    (v_max^2 - V_s^2) R^2 - 2 V_s^2 B R - 2 V_s^2 B^2 >= 0; (3) is R >= V_s B / (V_s - v_min).
    The set point's own lateral acceleration, (V_s / R) * its speed, then stays within
    (a_lat_max / v_max) * v_max = a_lat_max.
    """
    vs, b = limits.swarm_speed, offset_max
    turn = vs * limits.v_max / limits.a_lat_max
    k = limits.v_max**2 - vs**2
    if b == 0:  # every set point is the swarm centre: only the turn rate binds
        outer = inner = 0.0
    else:  # at V_s = v_max (or v_min) an offset set point cannot be flown in any turn: inf
        root = math.sqrt(vs**4 * b**2 + 2 * k * vs**2 * b**2)
        outer = (vs**2 * b + root) / k if k > 0 else math.inf
        inner = vs * b / (vs - limits.v_min) if vs > limits.v_min else math.inf
    bounds = {
        "swarm_speed * v_max / a_lat_max (a drone at v_max must keep up)": turn,
        f"the outer set point (offset_max={b:g} m) moving at most v_max": outer,
        f"the inner set point (offset_max={b:g} m) moving at least v_min": inner,
    }
    why = max(bounds, key=bounds.get)
    return bounds[why], why


# --- Analytic bounds on the sustained closing speed (see shared notes) -------------------


def closing_speed_bound(bearing: torch.Tensor, limits: FlightLimits) -> torch.Tensor:
    """Best closing speed the physics allows toward a set point at ``bearing`` (m/s).

    ``bearing`` is the direction from the drone to the set point in the swarm frame
    (0 = set point straight ahead). The drone picks a compliant velocity u (|u| in
    [v_min, v_max], u_x >= 0); its relative velocity is u - Vs e_x, and we maximise the
    component of it along the bearing: the fastest the distance can shrink at that instant.
    Ahead: v_max - Vs; abeam: v_max (flying straight at the set point while falling behind;
    the sustained straight-line value is sqrt(v_max^2 - Vs^2)); behind: Vs (only at +-90 deg,
    hence weaving). Evaluated by a dense search over the admissible velocities, so it holds
    for any parameters.
    """
    like = {"dtype": bearing.dtype, "device": bearing.device}
    speeds = torch.linspace(limits.v_min, limits.v_max, 33, **like)
    psis = torch.linspace(-math.pi / 2, math.pi / 2, 181, **like)
    v, psi = torch.meshgrid(speeds, psis, indexing="ij")
    wx = (v * torch.cos(psi) - limits.swarm_speed).reshape(-1)
    wy = (v * torch.sin(psi)).reshape(-1)
    proj = torch.cos(bearing)[..., None] * wx + torch.sin(bearing)[..., None] * wy
    return proj.amax(-1)


def command_bounds(limits: FlightLimits) -> tuple[list[float], list[float]]:
    """Bounds of the physical command (heading relative to the swarm, speed)."""
    return [-math.pi, limits.v_min], [math.pi, limits.v_max]


def normalize_command(
    heading: torch.Tensor, speed: torch.Tensor, limits: FlightLimits
) -> torch.Tensor:
    """Physical command -> the [-1, 1]^2 action the policies emit (inverse of ActionScaling)."""
    mid = 0.5 * (limits.v_min + limits.v_max)
    half = 0.5 * (limits.v_max - limits.v_min)
    return torch.stack((wrap_angle(heading) / math.pi, (speed - mid) / half), dim=-1).clamp(-1, 1)


def denormalize_action(action: torch.Tensor, limits: FlightLimits):
    """[-1, 1]^2 action -> (heading relative to the swarm, speed); same map as ActionScaling."""
    mid = 0.5 * (limits.v_min + limits.v_max)
    half = 0.5 * (limits.v_max - limits.v_min)
    return action[..., 0] * math.pi, mid + half * action[..., 1]
