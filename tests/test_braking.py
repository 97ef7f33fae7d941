"""Braking slower than accelerating (``env.a_brake``): its bound holds on every path that
moves the speed, its default is the old physics bit for bit, and the certificate's
reachability steps the speed as the simulator does."""

import math
import re
from dataclasses import replace

import pytest
import torch

from rlctl.certify.reach import _new_speed
from rlctl.envs.build import make_env
from rlctl.schema.checks import ConfigError
from rlctl.schema.env import validate_env
from rlctl.sim.physics import FlightLimits, _speed_step, braking


def _fly(cfg, env_spec, steps=60, n=128):
    """Bang-bang commands on ``train`` (the hardest on the limits): the env outputs."""
    sc = replace(cfg.scenario["train"], rel_heading=[-80.0, 80.0])
    env = make_env(env_spec, sc, num_envs=n, seed=3)
    td, outs = env.reset(), []
    gen = torch.Generator().manual_seed(0)
    for _ in range(steps):
        td["action"] = torch.randint(0, 2, (n, 2), generator=gen).float() * 2 - 1
        td = env.step(td)["next"]
        outs.append(td.clone())
    return outs


@pytest.mark.parametrize("roll_rate", [None, 60.0])
def test_speed_falls_at_most_a_brake_and_rises_at_most_a_max(cfg, roll_rate):
    env_spec = replace(cfg.env, a_brake=1.5, roll_rate=roll_rate)
    accel = torch.stack([td["accel"] for td in _fly(cfg, env_spec)])
    assert accel.min() >= -1.5 - 1e-3 and accel.max() <= env_spec.a_max + 1e-3
    # both bounds are reached: the bang-bang commands brake and accelerate at the limit
    assert accel.min() < -1.5 + 1e-3 and accel.max() > env_spec.a_max - 1e-3


def test_the_default_braking_is_the_old_speed_step_bit_for_bit():
    """``a_brake`` null: the speed step is the one written before braking had its own
    limit, ``clamp(-a_max h, a_max h)``, bit for bit; and ``a_brake = a_max`` is the same."""
    gen = torch.Generator().manual_seed(2)
    speed, target = 70 + 130 * torch.rand(2, 4096, generator=gen)
    for limits in (FlightLimits(), FlightLimits(a_brake=FlightLimits().a_max)):
        for h in (0.2, 1.0, 1 / 3):
            dv = (target - speed).clamp(-limits.a_max * h, limits.a_max * h)
            old = (speed + dv).clamp(limits.v_min, limits.v_max)
            assert torch.equal(_speed_step(speed, target, limits, h), old)


def test_a_brake_at_a_max_flies_the_default_env_bit_for_bit(cfg):
    default = _fly(cfg, cfg.env, steps=30)
    explicit = _fly(cfg, replace(cfg.env, a_brake=cfg.env.a_max), steps=30)
    for a, b in zip(default, explicit, strict=True):
        for key in ("drone_pos", "speed", "drone_heading", "observation", "reward"):
            assert torch.equal(a[key], b[key]), key


def test_braking_from_v_max_to_v_min_takes_the_braking_time():
    limits = FlightLimits(a_brake=1.5)
    speed, h, t = torch.tensor([limits.v_max]), 0.2, 0.0
    while speed.item() > limits.v_min:
        speed = _speed_step(speed, torch.tensor([limits.v_min]), limits, h)
        t += h
    expected = (limits.v_max - limits.v_min) / 1.5  # 86.7 s, against 13 s at a_max
    assert expected - 1e-6 <= t < expected + h + 1e-6
    # and speeding back up takes a_max's time
    t = 0.0
    while speed.item() < limits.v_max:
        speed = _speed_step(speed, torch.tensor([limits.v_max]), limits, h)
        t += h
    assert t == pytest.approx((limits.v_max - limits.v_min) / limits.a_max, abs=h + 1e-6)


def test_the_certificates_speed_step_is_the_simulators():
    """``rlctl certify``'s interval speed step, at a point, is the simulator's step."""
    gen = torch.Generator().manual_seed(1)
    for a_brake in (None, 0.7, 25.0):
        limits = FlightLimits(a_brake=a_brake)
        v = 70 + 130 * torch.rand(1000, generator=gen)
        cmd = 70 + 130 * torch.rand(1000, generator=gen)
        assert torch.equal(_new_speed(v, cmd, limits, 0.2), _speed_step(v, cmd, limits, 0.2))
        assert braking(limits) == (limits.a_max if a_brake is None else a_brake)


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"a_brake": 0.0}, "env.a_brake=0.0 is invalid: allowed > 0 m/s^2 and finite, or null"),
        ({"a_brake": -2.0}, "env.a_brake=-2.0 is invalid: allowed > 0 m/s^2 and finite, or null"),
        (
            {"a_brake": math.inf},
            "env.a_brake=inf is invalid: allowed > 0 m/s^2 and finite, or null",
        ),
        ({"a_brake": 2.0, "airframe": "A4"}, "allowed null with env.airframe=A4 (its own drag)"),
    ],
)
def test_a_bad_braking_limit_is_refused_in_one_line(cfg, values, message):
    with pytest.raises(ConfigError, match=re.escape(message)) as refused:
        validate_env(replace(cfg.env, **values))
    assert "\n" not in str(refused.value)
