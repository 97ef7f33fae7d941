"""Where a JSBSim airframe (``env.airframe``, ``rlctl.sim.airframe``) may fly."""

from __future__ import annotations

from rlctl.schema.checks import require
from rlctl.sim.airframe import MODELS, RATE_HZ

AIRFRAMES = ("point", *MODELS)


def check_airframe(env) -> None:
    """An airframe flies its own roll and limits, in still air, stepped in Python (no
    compile), each control step a whole number of the flight model's ticks. ``env``: the
    ``EnvSpec``."""
    require(env.airframe in AIRFRAMES, "env.airframe", env.airframe, " or ".join(AIRFRAMES))
    if env.airframe == "point":
        return
    why = f"with env.airframe={env.airframe}"
    require(env.roll_rate is None, "env.roll_rate", env.roll_rate, f"null {why} (its own roll)")
    require(env.a_brake is None, "env.a_brake", env.a_brake, f"null {why} (its own drag)")
    for key in ("wind_speed", "gust_sigma"):
        require(getattr(env, key) == 0, f"env.{key}", getattr(env, key), f"0 {why} (still air)")
    require(not env.compile, "env.compile", env.compile, f"false {why} (stepped in Python)")
    ticks = env.dt * RATE_HZ
    whole = abs(ticks - round(ticks)) < 1e-9 and round(ticks) >= 1
    require(whole, "env.dt", env.dt, f"a multiple of 1/{RATE_HZ} s {why} (its tick)")
