"""Typed config schemas (registered in Hydra's ConfigStore) and the checks Hydra cannot do.

Hydra rejects unknown keys and wrong types against these dataclasses; ``validate_*`` rejects
values outside the physics (v_min >= v_max, dt <= 0, ...) before any work starts, with a
message that names the key, the value and what is allowed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf

from rlctl.controllers.baselines import ControlSpec
from rlctl.controllers.optimal import OptimalSpec
from rlctl.controllers.registry import known_controllers
from rlctl.controllers.safeguards import SafeguardSpec
from rlctl.controllers.supervisor import SupervisorSpec, validate_zone_map
from rlctl.sim.physics import FlightLimits
from rlctl.sim.scenario import ScenarioSpec


class ConfigError(ValueError):
    """A config value outside what the code can honour."""


@dataclass
class EnvSpec:
    """YAML group ``env``: physics of the simulator and batching."""

    num_envs: int = 1024
    swarm_speed: float = 140.0
    v_min: float = 70.0
    v_max: float = 200.0
    a_max: float = 10.0
    a_lat_max: float = 30.0
    dt: float = 1.0
    substeps: int = 5
    compile: bool = False
    """torch.compile the physics step and the observation (experiments/results/benchmark_env.md)."""
    max_steps: int = 2000
    distance_scale: float = 5000.0
    """Scale of the distance squashing d / (d + scale) in the observation (m)."""

    def limits(self) -> FlightLimits:
        names = {f.name for f in fields(FlightLimits)}
        return FlightLimits(**{k: getattr(self, k) for k in names})


@dataclass
class RewardSpec:
    """YAML group ``reward``."""

    distance_weight: float = 1.0
    violation_penalty: float = 10.0
    closing_weight: float = 0.0
    """Weight of the distance closed per step, in units of swarm_speed * dt."""


@dataclass
class RecordSpec:
    episodes: int = 2
    """Episodes per scenario x controller drawn in ``eval.rrd`` (0 = no recording)."""


@dataclass
class EvalConfig:
    env: EnvSpec = field(default_factory=EnvSpec)
    control: ControlSpec = field(default_factory=ControlSpec)
    safeguards: SafeguardSpec = field(default_factory=SafeguardSpec)
    reward: RewardSpec = field(default_factory=RewardSpec)
    scenario: dict[str, ScenarioSpec] = field(default_factory=dict)
    """The scenario library; ``scenarios`` picks from it."""
    scenarios: list[str] = field(default_factory=lambda: ["catch_up", "spawn_ahead"])
    controllers: list[str] = field(default_factory=lambda: ["proportional"])
    episodes: int = 500
    seed: int = 0
    zigzag_threshold: float = 5.0
    """Heading sign changes count as a zigzag only beyond +-threshold degrees."""
    record: RecordSpec = field(default_factory=RecordSpec)
    progress: bool = True
    policy: str | None = None
    """Trained policy (policy file or training run directory) for the ``rl`` controller."""
    grid: str | None = None
    """Grid file from ``rlctl discretize`` for the ``grid`` controller (DISCRETE RL)."""
    supervisor: SupervisorSpec = field(default_factory=SupervisorSpec)
    optimal: OptimalSpec = field(default_factory=OptimalSpec)
    """Sampling-MPC settings of the ``optimal`` reference."""
    """Allocation map of the ``supervised`` controller (group ``supervisor``)."""


LEARNED_CONTROLLERS = ["rl", "rl+safeguards", "grid", "grid+safeguards", "supervised"]
"""Controllers loaded from files: ``rl`` from ``policy=``, ``grid`` from ``grid=``."""
REFERENCE_CONTROLLERS = ["optimal"]
"""The physical-limit reference (sampling MPC per scenario), not a flight controller."""


def register_schemas() -> None:
    from rlctl.analysis import schema as an
    from rlctl.train import schema as ts

    cs = ConfigStore.instance()
    cs.store(name="eval_schema", node=EvalConfig)
    cs.store(name="train_schema", node=ts.TrainConfig)
    cs.store(name="analyze_schema", node=an.AnalyzeConfig)
    cs.store(name="discretize_schema", node=an.DiscretizeConfig)
    cs.store(name="export_c_schema", node=an.ExportCConfig)
    from rlctl.reproduce import ReproduceConfig

    cs.store(name="reproduce_schema", node=ReproduceConfig)
    for group, node in [
        ("variant", ts.VariantSpec),
        ("algo", ts.AlgoSpec),
        ("model", ts.ModelSpec),
        ("collector", ts.CollectorSpec),
        ("replay_buffer", ts.ReplayBufferSpec),
        ("optim", ts.OptimSpec),
        ("logger", ts.LoggerSpec),
        ("train_eval", ts.TrainEvalSpec),
        ("env", EnvSpec),
        ("control", ControlSpec),
        ("safeguards", SafeguardSpec),
        ("reward", RewardSpec),
        ("scenario", ScenarioSpec),
        ("grid_spec", an.GridSpec),
        ("supervisor", SupervisorSpec),
        ("checks", an.ChecksSpec),
    ]:
        cs.store(group=group, name=f"{group}_schema", node=node)


# --- value checks --------------------------------------------------------------------


def _require(ok: bool, key: str, value, allowed: str) -> None:
    if not ok:
        raise ConfigError(f"{key}={value!r} is invalid: allowed {allowed}")


def _check_range(key: str, pair, lo: float = -math.inf, hi: float = math.inf) -> None:
    pair = list(pair)
    _require(len(pair) == 2 and pair[0] <= pair[1], key, pair, "[low, high] with low <= high")
    _require(lo <= pair[0] and pair[1] <= hi, key, pair, f"values within [{lo}, {hi}]")


def validate_env(env: EnvSpec) -> None:
    for key in ("swarm_speed", "v_min", "a_max", "a_lat_max", "dt", "distance_scale"):
        _require(getattr(env, key) > 0, f"env.{key}", getattr(env, key), "> 0")
    _require(env.v_min < env.v_max, "env.v_min", env.v_min, f"< env.v_max={env.v_max}")
    _require(
        env.v_min <= env.swarm_speed <= env.v_max,
        "env.swarm_speed",
        env.swarm_speed,
        f"within [env.v_min, env.v_max] = [{env.v_min}, {env.v_max}]",
    )
    for key in ("num_envs", "substeps", "max_steps"):
        _require(getattr(env, key) >= 1, f"env.{key}", getattr(env, key), ">= 1")


def validate_scenario(key: str, sc: ScenarioSpec, env: EnvSpec) -> None:
    _check_range(f"{key}.along", sc.along)
    _check_range(f"{key}.lateral", sc.lateral, 0.0)
    _check_range(f"{key}.rel_heading", sc.rel_heading, -90.0, 90.0)
    if sc.speed is not None:
        _check_range(f"{key}.speed", sc.speed, env.v_min, env.v_max)
    _require(sc.end_distance > 0, f"{key}.end_distance", sc.end_distance, "> 0")
    if sc.speed_tolerance is not None:
        _require(
            sc.speed_tolerance > 0, f"{key}.speed_tolerance", sc.speed_tolerance, "> 0 or null"
        )
    _require(sc.offset_max >= 0, f"{key}.offset_max", sc.offset_max, ">= 0")
    if sc.max_steps is not None:
        _require(sc.max_steps >= 1, f"{key}.max_steps", sc.max_steps, ">= 1 or null")
    farthest = math.hypot(max(abs(a) for a in sc.along), sc.lateral[1])
    _require(
        sc.max_distance > farthest,
        f"{key}.max_distance",
        sc.max_distance,
        f"> the farthest spawn distance {farthest:.0f} m",
    )
    sw = sc.swarm
    _check_range(f"{key}.swarm.turns", sw.turns, 0, 100)
    _check_range(f"{key}.swarm.first_straight", sw.first_straight, 0.0)
    _check_range(f"{key}.swarm.straight", sw.straight, 0.0)
    _check_range(f"{key}.swarm.turn_angle", sw.turn_angle, 0.0, 360.0)
    r_min = env.swarm_speed**2 / env.a_lat_max
    _check_range(f"{key}.swarm.turn_radius", sw.turn_radius, r_min)
    _require(
        sw.curve_radius_min >= r_min,
        f"{key}.swarm.curve_radius_min",
        sw.curve_radius_min,
        f">= swarm_speed^2 / a_lat_max = {r_min:.0f} m",
    )


def validate_eval(cfg: EvalConfig) -> None:
    validate_env(cfg.env)
    for name, sc in cfg.scenario.items():
        validate_scenario(f"scenario.{name}", sc, cfg.env)
    _require(
        len(cfg.scenarios) > 0,
        "scenarios",
        cfg.scenarios,
        f"a non-empty list of {sorted(cfg.scenario)}",
    )
    for name in cfg.scenarios:
        _require(name in cfg.scenario, "scenarios", name, f"one of {sorted(cfg.scenario)}")
    allowed = [*known_controllers(), *LEARNED_CONTROLLERS, *REFERENCE_CONTROLLERS]
    _require(
        len(cfg.controllers) > 0, "controllers", cfg.controllers, f"a non-empty list of {allowed}"
    )
    for name in cfg.controllers:
        _require(name in allowed, "controllers", name, f"one of {allowed}")
    for users, key, what in (
        (("rl",), "policy", "a policy file or run directory"),
        (("grid", "supervised"), "grid", "a grid file from rlctl discretize"),
    ):
        if any(c.partition("+")[0] in users for c in cfg.controllers):
            _require(
                getattr(cfg, key) is not None,
                key,
                getattr(cfg, key),
                f"{what} when controllers include {' or '.join(users)}",
            )
    validate_zone_map(cfg.supervisor)
    for key in ("candidates", "horizon"):
        value = getattr(cfg.optimal, key)
        _require(value >= 2, f"optimal.{key}", value, ">= 2")
    _require(
        0 < cfg.optimal.max_heading <= 90,
        "optimal.max_heading",
        cfg.optimal.max_heading,
        "in (0, 90] degrees",
    )
    _require(cfg.episodes >= 1, "episodes", cfg.episodes, ">= 1")
    _require(cfg.record.episodes >= 0, "record.episodes", cfg.record.episodes, ">= 0")
    _require(cfg.zigzag_threshold >= 0, "zigzag_threshold", cfg.zigzag_threshold, ">= 0 degrees")
    _require(
        0 < cfg.safeguards.margin < 90,
        "safeguards.margin",
        cfg.safeguards.margin,
        "in (0, 90) degrees",
    )
    _require(
        0 <= cfg.control.cone_margin < 90,
        "control.cone_margin",
        cfg.control.cone_margin,
        "in [0, 90) degrees",
    )
    _require(cfg.control.gain > 0, "control.gain", cfg.control.gain, "> 0")


def to_eval_config(cfg: DictConfig) -> EvalConfig:
    """Hydra's DictConfig -> a validated ``EvalConfig`` object."""
    obj = OmegaConf.to_object(cfg)
    validate_eval(obj)
    return obj
