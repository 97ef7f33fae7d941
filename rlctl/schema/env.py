"""``env`` (physics of the simulator), ``reward``, and the checks on scenarios they imply."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from rlctl.schema.checks import check_range, require
from rlctl.sim.physics import FlightLimits
from rlctl.sim.scenario import ScenarioSpec


@dataclass
class EnvSpec(FlightLimits):
    """YAML group ``env``: the flight limits plus how the simulator runs."""

    compile: bool = False
    """torch.compile the physics step and the observation (experiments/results/benchmark_env.md)."""
    max_steps: int = 2000
    """Time limit in control steps of a scenario that sets none."""
    distance_scale: float = 5000.0
    """Scale of the distance squashing d / (d + scale) in the observation (m)."""

    def limits(self) -> FlightLimits:
        """The physics alone, as the simulator and the controllers take it."""
        return FlightLimits(**{f.name: getattr(self, f.name) for f in fields(FlightLimits)})


@dataclass
class RewardSpec:
    """YAML group ``reward``: the terms of ``rlctl.envs.transforms.FormationReward``."""

    distance_weight: float = 1.0
    violation_penalty: float = 10.0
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


def validate_scenario(key: str, sc: ScenarioSpec, env: EnvSpec) -> None:
    """Spawn boxes, end conditions and swarm turns the drones can follow under ``env``."""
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
    sw = sc.swarm
    check_range(f"{key}.swarm.turns", sw.turns, 0, 100)
    check_range(f"{key}.swarm.first_straight", sw.first_straight, 0.0)
    check_range(f"{key}.swarm.straight", sw.straight, 0.0)
    check_range(f"{key}.swarm.turn_angle", sw.turn_angle, 0.0, 360.0)
    # The drone turns slowest at v_max (a_lat_max / v_max): to follow a swarm turn at any
    # speed it may fly, V_s / R <= a_lat_max / v_max. (V_s^2 / a_lat_max, the swarm's own
    # limit, is not enough: the probe broke the direction constraint just above it.)
    r_min = env.swarm_speed * env.v_max / env.a_lat_max
    why = f"swarm_speed * v_max / a_lat_max = {r_min:.0f} m (a drone at v_max must keep up)"
    check_range(f"{key}.swarm.turn_radius", sw.turn_radius, 0.0)
    require(
        sw.turn_radius[0] >= r_min,
        f"{key}.swarm.turn_radius",
        list(sw.turn_radius),
        f"radii >= {why}",
    )
    require(
        sw.curve_radius_min >= r_min,
        f"{key}.swarm.curve_radius_min",
        sw.curve_radius_min,
        f">= {why}",
    )


def validate_scenarios(library: dict[str, ScenarioSpec], env: EnvSpec) -> None:
    """Every scenario of the library under ``env``."""
    for name, sc in library.items():
        validate_scenario(f"scenario.{name}", sc, env)
