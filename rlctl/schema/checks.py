"""The one error type of a bad config value, and the helpers every ``validate_*`` uses."""

from __future__ import annotations

import math


class ConfigError(ValueError):
    """A config value outside what the code can honour: names key, value and allowed range."""


def require(ok: bool, key: str, value, allowed: str) -> None:
    """Raise ``ConfigError`` for ``key=value`` unless ``ok``; ``allowed`` says what would do."""
    if not ok:
        raise ConfigError(f"{key}={value!r} is invalid: allowed {allowed}")


def check_range(key: str, pair, lo: float = -math.inf, hi: float = math.inf) -> None:
    """``pair`` is ``[low, high]`` with ``lo <= low <= high <= hi``."""
    pair = list(pair)
    require(len(pair) == 2 and pair[0] <= pair[1], key, pair, "[low, high] with low <= high")
    require(lo <= pair[0] and pair[1] <= hi, key, pair, f"values within [{lo}, {hi}]")
