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

GRAVITY = 9.80665
"""Standard gravity (m/s^2): a coordinated turn at bank phi has lateral acceleration g tan(phi)."""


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
    """Largest change of speed per second (m/s^2); also the largest braking unless
    ``a_brake`` is set."""
    a_brake: float | None = None
    """Largest loss of speed per second (m/s^2), when braking differs from accelerating:
    a fixed wing sheds speed by drag (the JSBSim A-4 comes within 2 m/s of its 72.9 m/s
    floor from 140 m/s in 48.8 s, about 1.3 m/s^2, at idle with its speed brake out;
    experiments/results/realism/airframe_response.md). None: a_max."""
    a_lat_max: float = 30.0
    """Largest lateral acceleration (m/s^2): turn rate a_lat_max / v at speed v."""
    dt: float = 1.0
    """Control step (s): one command per step."""
    substeps: int = 5
    """Integration sub-steps per control step; at least what the direction guarantee needs
    (the validator names the bound)."""
    roll_rate: float | None = None
    """Roll dynamics (deg/s): the largest rate at which the bank angle changes, within the
    bank of a coordinated turn at a_lat_max, atan(a_lat_max / g); the drone then turns at
    g tan(bank) / v (``banked_step``). None: the paper's point model, whose turn rate jumps
    to its limit at once."""
    wind_speed: float = 0.0
    """Constant wind (m/s), blowing from a direction drawn per episode; the drone flies in
    the air mass, its ground velocity its airspeed along the heading plus the wind
    (``rlctl.sim.wind``). 0 with ``gust_sigma`` 0: still air."""
    gust_sigma: float = 0.0
    """Gust intensity (m/s, on each horizontal axis): first-order Dryden gusts, truncated
    at 4 sigma in magnitude."""
    gust_length: float = 533.4
    """Gust scale length L (m), the gust's time constant being L / swarm_speed: 1750 ft,
    MIL-F-8785C's scale above 2000 ft."""
    direction_constraint: str = "heading"
    """What d_drone of d_swarm . d_drone >= 0 is: "heading", the direction the drone points
    (the paper's; the wind does not change it), or "ground_track", its velocity over the
    ground (airspeed along the heading plus the wind)."""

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

    Longitudinal acceleration is bounded by a_max (braking by ``braking``), lateral
    acceleration v * turn_rate by a_lat_max (at the larger of the two speeds of the
    sub-step), and the speed stays within [v_min, v_max]. Returns the new heading, the new
    speed and the heading change.
    """
    new_speed = _speed_step(speed, target_speed, limits, h)
    max_turn = (limits.a_lat_max * h) / torch.maximum(speed, new_speed)
    turn = torch.clamp(wrap_angle(target_heading - heading), min=-max_turn, max=max_turn)
    return heading + turn, new_speed, turn


def _speed_step(speed, target_speed, limits: FlightLimits, h: float) -> torch.Tensor:
    """Speed toward its target by at most a_max h up and ``braking`` h down, within
    [v_min, v_max]."""
    dv = (target_speed - speed).clamp(-braking(limits) * h, limits.a_max * h)
    return (speed + dv).clamp(limits.v_min, limits.v_max)


def braking(limits: FlightLimits) -> float:
    """The largest loss of speed per second (m/s^2): ``a_brake``, or a_max."""
    return limits.a_max if limits.a_brake is None else limits.a_brake


def bank_limit(limits: FlightLimits) -> float:
    """Steepest bank of the roll-dynamics model (rad): a coordinated turn at a_lat_max."""
    return math.atan(limits.a_lat_max / GRAVITY)


def _roll_out_rate(limits: FlightLimits) -> float:
    """v_min p / g (1/rad): ``roll_out_turn`` is -ln cos(bank) over this."""
    return limits.v_min * math.radians(limits.roll_rate) / GRAVITY


def roll_out_turn(bank: torch.Tensor, limits: FlightLimits) -> torch.Tensor:
    """Most the heading turns while the wings roll level from ``bank`` (rad).

    Rolling at the limit p, the bank falls as phi - p t, and the heading turns by the
    integral of g tan(phi - p t) / v dt = (g / (v p)) (-ln cos phi); at v_min, the slowest
    speed, that bounds any roll-out whatever the speed does meanwhile. The sub-stepped
    roll-out (``banked_step`` turns at each sub-step's end bank) turns less: its sum is a
    lower Riemann sum of the same integral.
    """
    return -torch.log(torch.cos(bank)) / _roll_out_rate(limits)


def banked_step(
    heading: torch.Tensor,
    speed: torch.Tensor,
    bank: torch.Tensor,
    target_heading: torch.Tensor,
    target_speed: torch.Tensor,
    limits: FlightLimits,
    h: float,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """One sub-step of the roll-dynamics model: (heading, speed, heading change, bank).

    The bank phi moves by at most p h (p = ``roll_rate``) within +-``bank_limit``; the drone
    turns by g tan(phi) h / v, phi the sub-step's end bank and v its larger speed, so the
    lateral acceleration g tan(phi) stays within a_lat_max (to float rounding) as in
    ``step_limits``. The heading-hold autopilot banks toward the target as steeply as it may
    while it can still roll level before reaching it: with E the heading error, it demands
    the bank that turns exactly E in this sub-step when that is within p h (the next
    sub-step then levels without turning), else the steepest bank whose ``roll_out_turn``
    fits in what is left of E after this sub-step's largest turn, and at least p h (a bank
    within p h levels without turning, so it is safe, and the heading never stalls short
    of the target). So from wings level the heading never passes a still target; when the
    target moves toward the heading (a new command, or the swarm turning against the
    drone) it may pass the new one by up to a roll-out, but never the earlier target it
    was rolling toward, less what the target itself moved meanwhile. With p -> inf it is
    ``step_limits`` (tested).
    """
    new_speed = _speed_step(speed, target_speed, limits, h)
    v = torch.maximum(speed, new_speed)
    roll = math.radians(limits.roll_rate) * h
    steepest = bank_limit(limits)
    error = wrap_angle(target_heading - heading)
    side = torch.where(error < 0, -1.0, 1.0)
    gap = error.abs()
    toward = bank * side  # bank toward the target (negative: away from it)
    high = (toward + roll).clamp(max=steepest)
    low = (toward - roll).clamp(min=-steepest)
    land = torch.atan(gap * v / (GRAVITY * h))
    left = (gap - GRAVITY * h * torch.tan(high.clamp(min=0.0)) / v).clamp(min=0.0)
    approach = torch.acos(torch.exp(-left * _roll_out_rate(limits)))  # roll_out_turn^-1
    demand = torch.where(land <= roll, land, approach.clamp(min=roll))
    toward = torch.minimum(torch.maximum(demand, low), high)
    turn = side * (GRAVITY * h) * torch.tan(toward) / v
    return heading + turn, new_speed, turn, side * toward


def roll_lag(limits: FlightLimits, swarm_rate: float) -> tuple[float, float]:
    """How far past a cone edge the roll dynamics can carry the heading relative to the
    swarm, every command being inside the cone (rad), and how far a drone spawned wings
    level drifts from its spawn heading; the swarm turns at |rate| <= ``swarm_rate``.

    Derived in ``docs/methods.md`` (the guarantee under roll dynamics): a bank of
    b_s = atan(v_max swarm_rate / g) out-turns the swarm at any speed; past the edge by more
    than U = ``roll_out_turn(b_s)`` + g h tan(phi_max) / v_min the autopilot demands at
    least b_s, and it gets there within b_s / p + h of wings level; a wrong-way bank levels
    within phi_max / p + h and, by the anticipation, goes past the edge only by what the
    swarm turned meanwhile. So the excursion stays within
    L = U + swarm_rate ((b_s + phi_max) / p + 2 h), and a spawn's within
    swarm_rate (b_s / p + 2 h).
    """
    h = limits.dt / limits.substeps
    p, steepest = math.radians(limits.roll_rate), bank_limit(limits)
    hold = math.atan(limits.v_max * swarm_rate / GRAVITY)
    lazy = -math.log(math.cos(hold)) / _roll_out_rate(limits)
    lazy += GRAVITY * h * math.tan(steepest) / limits.v_min
    beyond_edge = lazy + swarm_rate * ((hold + steepest) / p + 2 * h)
    return beyond_edge, swarm_rate * (hold / p + 2 * h)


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
    bank: torch.Tensor | None = None,
    wind: tuple[torch.Tensor, torch.Tensor] | None = None,
):
    """Fly one control step of ``limits.substeps`` sub-steps under a constant command.

    The command heading is relative to the swarm, whose heading turns at ``swarm_rate``
    (constant over the step). Returns the drone's new (x, y, heading, speed), whether the
    direction constraint broke at any sub-step, and the new bank: with ``limits.roll_rate``
    set, ``bank`` is the state of the roll dynamics (``banked_step``); without, it is None
    in and out. ``wind`` (world frame, m/s, constant over the step) adds to the ground
    velocity; the constraint is cos(heading - swarm heading) >= 0, or with
    ``limits.direction_constraint`` "ground_track" the same on the ground velocity.
    """
    if (bank is None) != (limits.roll_rate is None):
        raise ValueError("a bank goes with roll dynamics (limits.roll_rate), and only with them")
    h = limits.dt / limits.substeps
    ground_track = wind is not None and limits.direction_constraint == "ground_track"
    violation = torch.zeros_like(speed, dtype=torch.bool)
    for k in range(1, limits.substeps + 1):
        sw = swarm_heading + swarm_rate * (k * h)
        target = sw + cmd_rel_heading
        if bank is None:
            new_heading, new_speed, turn = step_limits(heading, speed, target, cmd_speed, limits, h)
        else:
            new_heading, new_speed, turn, bank = banked_step(
                heading, speed, bank, target, cmd_speed, limits, h
            )
        mid = heading + 0.5 * turn
        ds = (0.5 * h) * (speed + new_speed)
        x = x + ds * torch.cos(mid)
        y = y + ds * torch.sin(mid)
        if wind is not None:
            x, y = x + wind[0] * h, y + wind[1] * h
        heading, speed = new_heading, new_speed
        if ground_track:  # along-swarm ground speed: v cos(rel heading) + wind . e_s
            along = speed * torch.cos(heading - sw) + wind[0] * torch.cos(sw)
            violation |= along + wind[1] * torch.sin(sw) < 0
        else:
            violation |= wrap_angle(heading - sw).abs() > math.pi / 2
    return x, y, heading, speed, violation, bank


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
