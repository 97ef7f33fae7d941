"""Roll dynamics (``env.roll_rate``): the limits hold, the autopilot never passes a still
target, the point model is its fast-roll limit, and the validator's edge is where it says."""

import math
from dataclasses import replace

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from rlctl.envs.build import make_env
from rlctl.schema.control import CONE_SLACK
from rlctl.schema.env import EnvSpec, least_roll_rate
from rlctl.sim.physics import (
    GRAVITY,
    FlightLimits,
    bank_limit,
    banked_step,
    integrate,
    roll_lag,
    roll_out_turn,
    step_limits,
    wrap_angle,
)

ROLLING = FlightLimits(roll_rate=60.0)


def _random_states(n: int, seed: int):
    gen = torch.Generator().manual_seed(seed)

    def uniform(lo, hi):
        return lo + (hi - lo) * torch.rand(n, generator=gen)

    return gen, uniform


def test_a_fast_roll_is_the_point_model():
    """With p -> inf every sub-step banks as the point model turns: same heading, speed."""
    _, uniform = _random_states(20_000, 0)
    heading, target = uniform(-3.0, 3.0), uniform(-3.0, 3.0)
    speed, target_speed = uniform(70.0, 200.0), uniform(70.0, 200.0)
    point = step_limits(heading, speed, target, target_speed, ROLLING, 0.2)
    fast = replace(ROLLING, roll_rate=1e9)
    rolled = banked_step(heading, speed, torch.zeros(20_000), target, target_speed, fast, 0.2)
    assert torch.allclose(rolled[2], point[2], atol=1e-6)
    assert torch.equal(rolled[1], point[1])


def test_bank_roll_rate_and_lateral_acceleration_stay_within_their_limits():
    n, h = 4096, 0.2
    _, uniform = _random_states(n, 1)
    heading, speed = uniform(-math.pi, math.pi), uniform(70.0, 200.0)
    bank = uniform(-1.0, 1.0) * bank_limit(ROLLING)
    gen = torch.Generator().manual_seed(2)
    for _ in range(200):  # bang-bang commands: the hardest on the limits
        target = heading + (torch.randint(0, 2, (n,), generator=gen) * 2 - 1) * 3.0
        target_speed = torch.randint(0, 2, (n,), generator=gen) * 130.0 + 70.0
        new_heading, new_speed, turn, new_bank = banked_step(
            heading, speed, bank, target, target_speed, ROLLING, h
        )
        assert new_bank.abs().max() <= bank_limit(ROLLING) * (1 + 1e-6)
        assert (new_bank - bank).abs().max() <= math.radians(ROLLING.roll_rate) * h * (1 + 1e-5)
        v = torch.maximum(speed, new_speed)
        # a coordinated turn: the heading turns at g tan(bank) / v, within a_lat_max
        assert torch.allclose(turn, GRAVITY * h * torch.tan(new_bank) / v, atol=1e-6)
        assert (v * turn.abs() / h).max() <= ROLLING.a_lat_max * (1 + 1e-5)
        heading, speed, bank = new_heading, new_speed, new_bank


@pytest.mark.parametrize("roll_rate", [10.0, 60.0, 300.0])
def test_the_heading_never_passes_a_still_target_and_reaches_it(roll_rate):
    """From wings level, any heading error up to 175 deg, speeds and speed commands."""
    n, lim = 4096, replace(ROLLING, roll_rate=roll_rate)
    _, uniform = _random_states(n, 3)
    target = torch.zeros(n)
    heading, speed = uniform(-1.0, 1.0) * math.radians(175.0), uniform(70.0, 200.0)
    target_speed, bank = uniform(70.0, 200.0), torch.zeros(n)
    side = torch.sign(target - heading)
    zero = torch.zeros(n)
    for _ in range(120):
        _, _, heading, speed, _, bank = integrate(
            zero, zero, heading, speed, zero, zero, target, target_speed, lim, bank
        )
        assert (side * (target - heading)).min() >= -1e-6  # never past the target
    assert (target - heading).abs().max() <= 1e-5 and bank.abs().max() <= 1e-5


def test_a_heading_reversal_takes_longer_the_slower_the_roll():
    """-80 -> +80 deg at 140 m/s (within 0.5 deg): the point model's time is a floor, and
    a slower roll costs time (13, 14, 16, 20 s at none, 300, 60, 20 deg/s, measured)."""
    times = {}
    for roll_rate in (None, 300.0, 60.0, 20.0):
        lim = replace(ROLLING, roll_rate=roll_rate)
        zero, heading = torch.zeros(1), torch.tensor([math.radians(-80.0)])
        speed, target = torch.tensor([140.0]), torch.tensor([math.radians(80.0)])
        bank = None if roll_rate is None else torch.zeros(1)
        for t in range(1, 200):
            *_, heading, speed, _, bank = integrate(
                zero, zero, heading, speed, zero, zero, target, speed, lim, bank
            )
            if (target - heading).abs().item() < math.radians(0.5):
                times[roll_rate] = t
                break
    assert times[None] <= times[300.0] <= times[60.0] < times[20.0], times


def test_roll_out_turn_matches_a_fine_roll_out():
    """Rolling level from 60 deg at 60 deg/s in 1 ms steps at v_min turns (g / (v p))
    (-ln cos phi)."""
    h, p = 1e-3, math.radians(60.0)
    bank, turned = math.radians(60.0), 0.0
    while bank > 0:
        bank = max(bank - p * h, 0.0)
        turned += GRAVITY * math.tan(bank) / ROLLING.v_min * h
    bound = roll_out_turn(torch.tensor(math.radians(60.0)), ROLLING).item()
    assert turned <= bound <= turned * 1.01


def test_the_least_roll_rate_is_the_edge_of_the_lag_bound():
    lim, rate = EnvSpec().limits(), 140.0 / 5500.0
    room = math.radians(10.0) - CONE_SLACK
    least = least_roll_rate(lim, rate, room)
    assert roll_lag(replace(lim, roll_rate=least), rate)[0] < room
    assert roll_lag(replace(lim, roll_rate=least / 1.002), rate)[0] >= room
    lags = [roll_lag(replace(lim, roll_rate=p), rate)[0] for p in (least, 2 * least, 1e4)]
    assert lags == sorted(lags, reverse=True)
    coarse = replace(lim, dt=10.0, substeps=1)  # one sub-step's turn alone is past the room
    assert least_roll_rate(coarse, rate, room) is None


def test_the_env_carries_the_bank_and_is_unchanged_without_roll(cfg):
    """The bank is state and observation only with roll dynamics on; its flight differs
    from the point model's, whose keys stay as they were."""
    scenario = cfg.scenario["catch_up"]
    point = make_env(cfg.env, scenario, num_envs=16, seed=2)
    rolled = make_env(replace(cfg.env, roll_rate=30.0), scenario, num_envs=16, seed=2)
    check_env_specs(rolled)
    td_point, td_rolled = point.reset(), rolled.reset()
    assert "bank" not in td_point and torch.equal(td_rolled["bank"], torch.zeros(16))
    action = torch.tensor([[0.4, 1.0]]).expand(16, 2)
    for _ in range(3):
        td_point = point.step(td_point.set("action", action))["next"]
        td_rolled = rolled.step(td_rolled.set("action", action))["next"]
    assert td_rolled["bank"].abs().max() > 0
    lag = wrap_angle(td_point["drone_heading"] - td_rolled["drone_heading"])
    assert (lag.abs() > 1e-3).all()  # the rolled drones turn later
