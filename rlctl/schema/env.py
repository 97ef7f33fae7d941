"""``env`` (physics of the simulator), ``reward``, and the checks on scenarios they imply."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

import torch

from rlctl.schema.airframe import check_airframe
from rlctl.schema.checks import check_range, require
from rlctl.schema.control import CONE_SLACK, ControlSpec
from rlctl.sim.physics import FlightLimits, min_turn_radius, roll_lag
from rlctl.sim.randomize import RANDOMIZABLE
from rlctl.sim.scenario import ScenarioSpec
from rlctl.sim.sensing import Sensing
from rlctl.sim.wind import GUST_TRUNCATION, wind_bound


@dataclass
class EnvSpec(FlightLimits):
    """YAML group ``env``: the flight limits plus how the simulator runs."""

    compile: bool = False
    """torch.compile the physics step and the observation (experiments/results/benchmark_env.md)."""
    max_steps: int = 2000
    """Time limit in control steps of a scenario that sets none."""
    distance_scale: float = 5000.0
    """Scale of the distance squashing d / (d + scale) in the observation (m)."""
    action_delay: int = 0
    """Control steps between a command and the step it is flown in (actuation and datalink
    delay). Until the first command lands the drone holds its spawn heading relative to the
    swarm and its spawn speed. Commands are relative to the swarm, so a delayed command
    inside the cone is still inside it when flown (``docs/methods.md``)."""
    position_noise: float = 0.0
    """Sensing (``rlctl.sim.sensing``): standard deviation of a fix of the drone's position
    relative to its set point, per axis (m). Controllers see the fix; the physics, the join
    test, the reward and the metrics the truth."""
    heading_noise: float = 0.0
    """Standard deviation of a fix of the drone's heading relative to the swarm (deg)."""
    fix_interval: int = 1
    """Control steps between fixes; in between a controller sees the last fix (stale)."""
    airframe: str = "point"
    """What flies the drone: "point", the kinematic model above, or "A4", a JSBSim 6-DOF
    Douglas A-4 flown by a track- and speed-hold autopilot on the same commands
    (``rlctl.sim.airframe``; ``pip install rlctl[jsbsim]``), a cross-check, not a model
    to train on."""
    randomize: list[str] = field(default_factory=list)
    """Disturbances each episode draws its own level of, uniform from none to the value
    set here (``rlctl.sim.randomize``): any of wind_speed, gust_sigma, position_noise,
    heading_noise, action_delay. Domain randomization for training."""

    def limits(self) -> FlightLimits:
        """The physics alone, as the simulator and the controllers take it."""
        return FlightLimits(**{f.name: getattr(self, f.name) for f in fields(FlightLimits)})

    def sensing(self) -> Sensing:
        """What the controllers see of the state (exact and fresh by default)."""
        return Sensing(self.position_noise, math.radians(self.heading_noise), self.fix_interval)


def require_exact_sensing(env: EnvSpec, prefix: str, why: str) -> None:
    """Refuse sensing errors or stale fixes, naming the first key set: ``why`` says what
    needs exact, fresh observations."""
    exact = {"position_noise": 0.0, "heading_noise": 0.0, "fix_interval": 1}
    for key, value in exact.items():
        require(
            getattr(env, key) == value, f"{prefix}env.{key}", getattr(env, key), f"{value:g} {why}"
        )


@dataclass
class RewardSpec:
    """YAML group ``reward``: the terms of ``rlctl.envs.transforms.FormationReward``."""

    distance_weight: float = 1.0
    """w_d: each step costs w_d d / (d + env.distance_scale), d the distance to the set
    position, so the sooner the drone joins the higher the return."""
    violation_penalty: float = 10.0
    """w_v: the cost of a step whose velocity points against the swarm's
    (d_swarm . d_drone < 0)."""
    closing_weight: float = 0.0
    """Weight of the distance closed per step, in units of swarm_speed * dt."""


def validate_env(env: EnvSpec) -> None:
    """Positive limits, v_min < v_max and a swarm speed the drone can fly."""
    for key in ("swarm_speed", "v_min", "a_max", "a_lat_max", "dt", "distance_scale"):
        require(getattr(env, key) > 0, f"env.{key}", getattr(env, key), "> 0")
    require(env.v_min < env.v_max, "env.v_min", env.v_min, f"< env.v_max={env.v_max}")
    require(
        env.v_min <= env.swarm_speed <= env.v_max,
        "env.swarm_speed",
        env.swarm_speed,
        f"within [env.v_min, env.v_max] = [{env.v_min}, {env.v_max}]",
    )
    for key in ("substeps", "max_steps"):
        require(getattr(env, key) >= 1, f"env.{key}", getattr(env, key), ">= 1")
    for key, unit in (("roll_rate", "deg/s"), ("a_brake", "m/s^2")):
        value = getattr(env, key)
        finite = value is None or (0 < value < math.inf)
        require(finite, f"env.{key}", value, f"> 0 {unit} and finite, or null")
    require(env.action_delay >= 0, "env.action_delay", env.action_delay, ">= 0 control steps")
    _check_wind(env)
    for key, unit in (("position_noise", "m"), ("heading_noise", "deg")):
        require(getattr(env, key) >= 0, f"env.{key}", getattr(env, key), f">= 0 {unit}")
    require(env.fix_interval >= 1, "env.fix_interval", env.fix_interval, ">= 1 control steps")
    check_airframe(env)
    for key in env.randomize:
        require(key in RANDOMIZABLE, "env.randomize", key, f"keys among {RANDOMIZABLE}")
        require(getattr(env, key) > 0, f"env.{key}", getattr(env, key), "> 0 to randomize it")
    require(
        len(set(env.randomize)) == len(env.randomize), "env.randomize", env.randomize, "no repeat"
    )


DIRECTION_CONSTRAINTS = ("heading", "ground_track")


def _check_wind(env: EnvSpec) -> None:
    """Non-negative wind and gusts, and a wind bound under which a straight formation can
    still be held: the airspeed that does it, V_s -+ the wind, within [v_min, v_max]."""
    require(
        env.direction_constraint in DIRECTION_CONSTRAINTS,
        "env.direction_constraint",
        env.direction_constraint,
        " or ".join(DIRECTION_CONSTRAINTS),
    )
    require(env.wind_speed >= 0, "env.wind_speed", env.wind_speed, ">= 0 m/s")
    require(env.gust_sigma >= 0, "env.gust_sigma", env.gust_sigma, ">= 0 m/s")
    require(env.gust_length > 0, "env.gust_length", env.gust_length, "> 0 m")
    room = min(env.swarm_speed - env.v_min, env.v_max - env.swarm_speed)
    _require_wind_within(
        env,
        room,
        f": the wind plus {GUST_TRUNCATION:g} env.gust_sigma must leave a straight formation "
        f"flyable, env.swarm_speed -+ it within [env.v_min, env.v_max] = "
        f"[{env.v_min}, {env.v_max}]",
    )


def _require_wind_within(env: EnvSpec, room: float, why: str) -> None:
    """The wind bound (wind + its gusts' cut) within ``room`` m/s, naming ``wind_speed``
    while the gusts alone fit, else ``gust_sigma``, with the most it may be."""
    if GUST_TRUNCATION * env.gust_sigma <= room:
        key, left = "wind_speed", room - GUST_TRUNCATION * env.gust_sigma
    else:
        key, left = "gust_sigma", max(room - env.wind_speed, 0.0) / GUST_TRUNCATION
    require(wind_bound(env) <= room, f"env.{key}", getattr(env, key), f"<= {left:.2f} m/s{why}")


def validate_scenario(
    key: str,
    sc: ScenarioSpec,
    env: EnvSpec,
    control: ControlSpec | None = None,
) -> None:
    """Spawn boxes, end conditions and swarm turns the drones can follow under ``env``,
    inside the safeguards' guarantee with ``control``'s cone margin (default when None)."""
    check_range(f"{key}.along", sc.along)
    check_range(f"{key}.lateral", sc.lateral, 0.0)
    check_range(f"{key}.rel_heading", sc.rel_heading, -90.0, 90.0)
    if sc.speed is not None:
        check_range(f"{key}.speed", sc.speed, env.v_min, env.v_max)
    require(sc.end_distance > 0, f"{key}.end_distance", sc.end_distance, "> 0")
    if sc.speed_tolerance is not None:
        require(sc.speed_tolerance > 0, f"{key}.speed_tolerance", sc.speed_tolerance, "> 0 or null")
    require(sc.offset_max >= 0, f"{key}.offset_max", sc.offset_max, ">= 0")
    if sc.max_steps is not None:
        require(sc.max_steps >= 1, f"{key}.max_steps", sc.max_steps, ">= 1 or null")
    farthest = math.hypot(max(abs(a) for a in sc.along), sc.lateral[1])
    require(
        sc.max_distance > farthest,
        f"{key}.max_distance",
        sc.max_distance,
        f"> the farthest spawn distance {farthest:.0f} m",
    )
    _check_spawn_outside_end(key, sc)
    sw = sc.swarm
    check_range(f"{key}.swarm.turns", sw.turns, 0, 100)
    check_range(f"{key}.swarm.first_straight", sw.first_straight, 0.0)
    check_range(f"{key}.swarm.straight", sw.straight, 0.0)
    check_range(f"{key}.swarm.turn_angle", sw.turn_angle, 0.0, 360.0)
    check_range(f"{key}.swarm.turn_radius", sw.turn_radius, 0.0)
    # The whole domain of the guarantee: every set point flyable, every turn followable
    # (rlctl.sim.physics.min_turn_radius); the slight curve of straights counts as a turn.
    r_min, why = min_turn_radius(env.limits(), sc.offset_max)
    require(
        sw.curve_radius_min >= r_min,
        f"{key}.swarm.curve_radius_min",
        sw.curve_radius_min,
        f">= {r_min:.0f} m, set by {why}",
    )
    if sw.turns[1] > 0:
        require(
            sw.turn_radius[0] >= r_min,
            f"{key}.swarm.turn_radius",
            list(sw.turn_radius),
            f"radii >= {r_min:.0f} m, set by {why}",
        )
        require(
            sw.turn_radius[1] < sw.curve_radius_min,
            f"{key}.swarm.turn_radius",
            list(sw.turn_radius),
            f"radii < swarm.curve_radius_min = {sw.curve_radius_min:.0f} m (a turn is "
            "tighter than the straights' slight curve)",
        )
    control = control or ControlSpec()
    _check_turn_following(key, sc, env, control)
    if env.roll_rate is not None:
        _check_roll(key, sc, env, control)
    if env.direction_constraint == "ground_track" and wind_bound(env) > 0:
        _check_ground_track(key, sc, env, control)
    if env.action_delay:  # the held spawn heading is a command: inside the cone, as all are
        widest = 90.0 - control.cone_margin
        _require_spawn_within(
            key,
            sc,
            widest,
            f"within +-{widest:g} deg (90 - control.cone_margin): with env.action_delay="
            f"{env.action_delay} the drone flies its spawn heading until the first command",
        )


def _require_spawn_within(key: str, sc: ScenarioSpec, widest: float, allowed: str) -> None:
    """Every spawn heading of ``sc`` within +-``widest`` deg of the swarm's."""
    ok = max(abs(a) for a in sc.rel_heading) <= widest
    require(ok, f"{key}.rel_heading", list(sc.rel_heading), allowed)


def _check_turn_following(key: str, sc: ScenarioSpec, env: EnvSpec, control: ControlSpec) -> None:
    """Sub-steps vs the cone margin, the last term of the guarantee's domain (derived in
    ``docs/methods.md``).

    A heading inside the constraint, |h| <= 90 deg, and a command the direction rule lets
    through, |c| <= 90 - m + slack, differ by at most 180 - min(m, 2 (m - slack)); the
    swarm's turn during one sub-step, (V_s / R) dt / substeps on the scenario's tightest
    turn R, adds to it. Past 180 deg the drone turns the short way round, which is the wrong
    way and breaks the constraint (seen with dt=10, substeps=1 on ``turning``). So that
    rotation must stay under it. (a_max is not a term: the constraint and the safeguards'
    progress hold at any a_max; only the time to join grows as it shrinks, see the docs.)
    With ``env.action_delay`` the command flown is older than the heading it meets, but the
    heading then never leaves the cone (spawns inside it, every command inside it).
    """
    edge = turn_following_edge(sc, env, control)
    require(
        env.substeps >= edge.substeps,
        "env.substeps",
        env.substeps,
        f">= {edge.substeps}: the swarm must turn less than control.cone_margin="
        f"{control.cone_margin:g} deg per sub-step on {key}'s tightest turn (radius "
        f"{edge.radius:.0f} m, env.dt={env.dt:g} s)",
    )


@dataclass(frozen=True)
class TurnFollowingEdge:
    """The least ``env.substeps`` inside the guarantee's domain, on the tightest turn."""

    substeps: int
    radius: float
    """The scenario's tightest swarm turn (m)."""


def tightest_turn(sc: ScenarioSpec) -> float:
    """Radius of the scenario's tightest swarm turn, the straights' slight curve included (m)."""
    sw = sc.swarm
    return min(sw.curve_radius_min, sw.turn_radius[0] if sw.turns[1] > 0 else math.inf)


def turn_following_edge(sc: ScenarioSpec, env: EnvSpec, control: ControlSpec) -> TurnFollowingEdge:
    """Where ``_check_turn_following``'s bound lies (the property test samples there)."""
    radius = tightest_turn(sc)
    margin = math.radians(control.cone_margin)
    margin = min(margin, 2 * (margin - CONE_SLACK))  # both edges let through with the slack
    per_step = env.swarm_speed / radius * env.dt
    substeps = math.floor(per_step / margin * (1 + 1e-6)) + 1  # float32 flies it: a hair over
    return TurnFollowingEdge(substeps, radius)


def _check_roll(key: str, sc: ScenarioSpec, env: EnvSpec, control: ControlSpec) -> None:
    """Roll dynamics against the cone margin and the spawn headings (``roll_lag``, derived
    in ``docs/methods.md``): how far the heading may go past the cone's edge must stay
    inside the margin the direction rule leaves, and a spawn's drift inside the constraint."""
    limits, radius = env.limits(), tightest_turn(sc)
    rate = env.swarm_speed / radius
    room = math.radians(control.cone_margin) - CONE_SLACK
    beyond_edge, drift = roll_lag(limits, rate)
    if beyond_edge >= room:
        least = least_roll_rate(limits, rate, room)
        allowed = (
            f">= {least:.1f} deg/s"
            if least is not None
            else f"no roll rate at env.substeps={env.substeps}"
        )
        require(
            False,
            "env.roll_rate",
            env.roll_rate,
            f"{allowed}: on {key}'s tightest turn (radius {radius:.0f} m) the heading may go "
            f"{math.degrees(beyond_edge):.1f} deg past the cone's edge, more than "
            f"control.cone_margin={control.cone_margin:g} deg leaves (or raise the margin or "
            "env.substeps)",
        )
    widest = 90.0 - math.degrees(drift)
    _require_spawn_within(
        key,
        sc,
        widest,
        f"within +-{widest:.2f} deg: with env.roll_rate={env.roll_rate:g} a drone spawned wings "
        f"level may drift {math.degrees(drift):.2f} deg before it out-turns the swarm",
    )


def _check_ground_track(key: str, sc: ScenarioSpec, env: EnvSpec, control: ControlSpec) -> None:
    """The constraint on the ground track: ``ground_track_room`` is the wind it allows."""
    room, widest, why = ground_track_room(sc, env, control)
    fix = f"narrow {key}.rel_heading"
    fix += " to the cone" if why == "a spawn heading" else " or raise control.cone_margin"
    _require_wind_within(
        env,
        room,
        f" on {key} with env.direction_constraint=ground_track and "
        f"env.wind_speed={env.wind_speed:g}, env.gust_sigma={env.gust_sigma:g}: {why} "
        f"lets the drone fly {math.degrees(widest):.2f} deg off the swarm's heading, where "
        f"env.v_min's along-swarm part, {room:.2f} m/s, is the most wind it outruns ({fix})",
    )


def ground_track_room(
    sc: ScenarioSpec, env: EnvSpec, control: ControlSpec
) -> tuple[float, float, str]:
    """The largest wind bound (m/s, gusts included) under which the safeguards keep the
    ground track compliant, v_min cos(r) at the widest relative heading r the drone can
    fly; r (rad) and what sets it.

    r is the cone's edge C = 90 - m + slack (past it the direction rule turns the drone
    back; under roll dynamics C + ``roll_lag``), or a spawn heading outside it (plus the
    roll's spawn drift): the heading never goes wider (``docs/methods.md``)."""
    edge = math.radians(90.0 - control.cone_margin) + CONE_SLACK
    spawn = math.radians(max(abs(a) for a in sc.rel_heading))
    if env.roll_rate is not None:
        beyond_edge, drift = roll_lag(env.limits(), env.swarm_speed / tightest_turn(sc))
        edge, spawn = edge + beyond_edge, spawn + drift
    widest = max(edge, spawn)
    why = "a spawn heading" if spawn > edge else "the cone's edge"
    return env.v_min * max(math.cos(widest), 0.0), widest, why


def least_roll_rate(limits: FlightLimits, swarm_rate: float, room: float) -> float | None:
    """The least roll rate (deg/s) whose ``roll_lag`` fits in ``room`` (rad), to 0.1 %;
    None if none does (the lag's floor, 2 h swarm_rate plus one sub-step's turn, is past it).
    The lag falls as the roll rate grows, so a bisection finds the edge."""

    def lag(p: float) -> float:
        return roll_lag(replace(limits, roll_rate=p), swarm_rate)[0]

    low, high = 1e-2, 1e7
    if lag(high) >= room:
        return None
    while high > low * 1.001:
        mid = math.sqrt(low * high)
        low, high = (low, mid) if lag(mid) < room else (mid, high)
    return high


SPAWN_OUTSIDE_MIN = 0.1
"""Smallest share of a spawn box outside the end disc (spawns inside it are redrawn)."""


def _check_spawn_outside_end(key: str, sc: ScenarioSpec) -> None:
    """Enough of the spawn box lies beyond ``end_distance`` for the redraws to end fast."""
    grid = (torch.arange(64) + 0.5) / 64
    along = sc.along[0] + (sc.along[1] - sc.along[0]) * grid
    lateral = sc.lateral[0] + (sc.lateral[1] - sc.lateral[0]) * grid
    share = (torch.hypot(along[:, None], lateral[None, :]) > sc.end_distance).float().mean()
    require(
        share.item() >= SPAWN_OUTSIDE_MIN,
        f"{key}.end_distance",
        sc.end_distance,
        f"small enough that >= {SPAWN_OUTSIDE_MIN:.0%} of the spawn box (along x lateral) "
        f"lies beyond it (now {share.item():.0%})",
    )


def validate_scenarios(
    library: dict[str, ScenarioSpec],
    names,
    env: EnvSpec,
    control: ControlSpec | None = None,
) -> None:
    """The scenarios of the library a run flies (``names``) under ``env`` and the
    controllers' ``control`` (default when None).

    Only those: a library entry the run never uses cannot refuse it (a tight ``turning``
    scenario would otherwise block every run with a smaller ``env.a_lat_max``).
    """
    for name in dict.fromkeys(names):
        validate_scenario(f"scenario.{name}", library[name], env, control)
