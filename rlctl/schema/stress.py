"""``rlctl stress``: an evaluation config, and the disturbance levels flown on it."""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from typing import Any

from omegaconf import OmegaConf
from omegaconf.errors import ValidationError

from rlctl.schema.checks import ConfigError, require
from rlctl.schema.env import EnvSpec
from rlctl.schema.eval import EvalConfig, validate_eval

DISTURBANCES = (
    "roll_rate",
    "a_brake",
    "wind_speed",
    "gust_sigma",
    "gust_length",
    "action_delay",
    "position_noise",
    "heading_noise",
    "fix_interval",
)
"""The ``env`` keys a stress sweep may vary: the realism options (``docs/methods.md``)."""


@dataclass
class StressConfig(EvalConfig):
    """``rlctl stress``: an ``rlctl eval`` config, flown once per level of each disturbance.

    Every other key stays as given, so the same episodes are flown at every level.
    """

    disturbances: list[str] = field(default_factory=lambda: ["roll_rate", "action_delay"])
    """The keys of ``levels`` swept, one table each; the others keep the ``env`` value."""
    levels: dict[str, list[Any]] = field(default_factory=dict)
    """Per ``env`` key (one of ``DISTURBANCES``), its values in order, one column each."""


@dataclass(frozen=True)
class Level:
    """One column of a stress table: ``env.<key>=<value>`` and the eval config it runs."""

    key: str
    value: Any
    config: EvalConfig

    @property
    def label(self) -> str:
        """``60`` (``null`` for None): the level's column title."""
        return "null" if self.value is None else str(self.value)

    @property
    def name(self) -> str:
        """``roll_rate=60``: the level's directory."""
        return f"{self.key}={self.label}"


def _env_with(env: EnvSpec, key: str, value) -> EnvSpec:
    """``env`` with ``key`` set to ``value``, typed as the schema types it."""
    try:
        node = OmegaConf.merge(OmegaConf.structured(env), {key: value})
    except ValidationError as err:
        kind = type(getattr(env, key)).__name__ if getattr(env, key) is not None else "number"
        typed = next(f.type for f in fields(EnvSpec) if f.name == key)  # e.g. "float | None"
        raise ConfigError(
            f"levels.{key}={value!r} is invalid: allowed a value of env.{key}'s type "
            f"({kind}{' or null' if 'None' in str(typed) else ''})"
        ) from err
    return OmegaConf.to_object(node)


def stress_levels(cfg: StressConfig) -> list[Level]:
    """Every level of every swept disturbance, each config checked (``validate_eval``);
    a refused level names itself, then the key and the range the guarantees need."""
    require(len(cfg.disturbances) > 0, "disturbances", cfg.disturbances, "a non-empty list")
    require(
        len(set(cfg.disturbances)) == len(cfg.disturbances),
        "disturbances",
        cfg.disturbances,
        "each key once",
    )
    for key in cfg.levels:
        require(
            key in DISTURBANCES, f"levels.{key}", cfg.levels[key], f"a key among {DISTURBANCES}"
        )
    levels = []
    for key in cfg.disturbances:
        require(key in DISTURBANCES, "disturbances", key, f"keys of env among {DISTURBANCES}")
        require(key in cfg.levels, "disturbances", key, f"a key of levels {sorted(cfg.levels)}")
        values = cfg.levels[key]
        require(len(values) > 0, f"levels.{key}", values, "a non-empty list of values")
        envs = [_env_with(cfg.env, key, value) for value in values]
        typed = [getattr(env, key) for env in envs]
        require(len(set(typed)) == len(typed), f"levels.{key}", values, "no value twice")
        for value, env in zip(values, envs, strict=True):
            level_cfg = replace(cfg, env=env)
            try:
                validate_eval(level_cfg)
            except ConfigError as err:
                raise ConfigError(f"levels.{key}={value!r} (as env.{key}): {err}") from None
            levels.append(Level(key, value, _as_eval(level_cfg)))
    return levels


def _as_eval(cfg: StressConfig) -> EvalConfig:
    """The plain eval config of one level (what ``rlctl eval`` would run)."""
    keys = EvalConfig.__dataclass_fields__
    return EvalConfig(**{k: getattr(cfg, k) for k in keys})
