"""The user's error types (a bad config value, an unusable file), and the helpers every
``validate_*`` uses. Torch-free: the CLI reports them without loading torch."""

from __future__ import annotations

import dataclasses
import math


class ConfigError(ValueError):
    """A config value outside what the code can honour: names key, value and allowed range."""


class ArtifactError(ValueError):
    """A policy, grid or checkpoint file that cannot be used, and why."""


def require(ok: bool, key: str, value, allowed: str) -> None:
    """Raise ``ConfigError`` for ``key=value`` unless ``ok``; ``allowed`` says what would do."""
    if not ok:
        raise ConfigError(f"{key}={value!r} is invalid: allowed {allowed}")


def check_range(key: str, pair, lo: float = -math.inf, hi: float = math.inf) -> None:
    """``pair`` is ``[low, high]`` with ``lo <= low <= high <= hi``."""
    pair = list(pair)
    require(len(pair) == 2 and pair[0] <= pair[1], key, pair, "[low, high] with low <= high")
    require(lo <= pair[0] and pair[1] <= hi, key, pair, f"values within [{lo}, {hi}]")


def check_known_and_finite(obj, prefix: str = "") -> None:
    """No key that the schema lacks (``+env.vmin=80``), no NaN or infinity anywhere.

    Hydra's ``+key=value`` adds a key even to a typed config, and OmegaConf accepts ``inf``
    for a float; neither can mean anything in a physics or training config.
    """
    if dataclasses.is_dataclass(obj):
        known = [f.name for f in dataclasses.fields(obj)]
        for name in vars(obj):
            require(name in known, f"{prefix}{name}", getattr(obj, name), f"a key of {known}")
        for name in known:
            check_known_and_finite(getattr(obj, name), f"{prefix}{name}.")
    elif isinstance(obj, dict):
        for key, value in obj.items():
            check_known_and_finite(value, f"{prefix}{key}.")
    elif isinstance(obj, list | tuple):
        for i, value in enumerate(obj):
            check_known_and_finite(value, f"{prefix.rstrip('.')}[{i}].")
    elif isinstance(obj, float):
        require(math.isfinite(obj), prefix.rstrip("."), obj, "a finite number")
