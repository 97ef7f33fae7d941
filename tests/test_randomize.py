"""Domain randomization (``env.randomize``): each episode flies its own level of each listed
disturbance, from none to the env's value, and flies it exactly as an env set to that
level would; the levels are the episode's, whatever its batch."""

import pytest
import torch
from tensordict import TensorDict

from rlctl.cli import main
from rlctl.envs.formation import DroneFormationEnv
from rlctl.sim.physics import FlightLimits
from rlctl.sim.randomize import DELAY, scale_key
from rlctl.sim.sensing import Sensing

from .conftest import eval_config
from .test_delay import _commands, _step

CFG = eval_config()
N = 16


def _env(n=N, first=0, limits=None, **kw) -> DroneFormationEnv:
    return DroneFormationEnv(
        limits or CFG.env.limits(),
        CFG.scenario["catch_up"],
        n,
        2000,
        seed=4,
        first_episode=first,
        **kw,
    )


def test_a_drawn_delay_flies_as_that_fixed_delay():
    randomized = _env(action_delay=3, randomize=("action_delay",))
    randomized.reset()
    k = randomized.runtime_state()["state"][DELAY]
    assert set(k.tolist()) == {0, 1, 2, 3}  # every level from none to the env's value
    fixed = {d: _env(action_delay=d) for d in range(4)}
    for env in fixed.values():
        env.reset()
    for command in _commands(N, 10):
        out = _step(randomized, command)
        by_delay = {d: _step(env, command) for d, env in fixed.items()}
        for e in range(N):
            want = by_delay[int(k[e])]
            for key in ("drone_pos", "drone_heading", "speed"):
                assert torch.equal(out[key][e], want[key][e]), (e, key)


def test_a_drawn_wind_and_gust_fly_as_that_fixed_wind():
    limits = FlightLimits(wind_speed=20.0, gust_sigma=3.0)
    randomized = _env(limits=limits, randomize=("wind_speed", "gust_sigma"))
    randomized.reset()
    state = randomized.runtime_state()["state"]
    u_wind, u_gust = state[scale_key("wind_speed")], state[scale_key("gust_sigma")]
    assert 0 <= u_wind.min() < 0.3 and 0.7 < u_wind.max() < 1 and not torch.equal(u_wind, u_gust)
    speed = torch.hypot(state["wind_x"], state["wind_y"])
    assert torch.allclose(speed, 20.0 * u_wind, rtol=1e-6)
    commands = _commands(N, 8)
    outs = [_step(randomized, c) for c in commands]
    for e in (0, 5, 11):  # the same episode in an env set to its levels
        level = FlightLimits(wind_speed=20.0 * float(u_wind[e]), gust_sigma=3.0 * float(u_gust[e]))
        fixed = _env(limits=level)
        fixed.reset()
        for command, out in zip(commands, outs, strict=True):
            want = _step(fixed, command)
            assert torch.allclose(out["drone_pos"][e], want["drone_pos"][e], rtol=0, atol=1e-3)


def test_a_drawn_noise_senses_as_that_fixed_noise():
    sensing = Sensing(position_noise=50.0, heading_noise=0.1, fix_interval=2)
    randomized = _env(sensing=sensing, randomize=("position_noise", "heading_noise"))
    outs = [randomized.reset()]
    state = randomized.runtime_state()["state"]
    u_pos, u_head = state[scale_key("position_noise")], state[scale_key("heading_noise")]
    commands = _commands(N, 5)
    outs += [_step(randomized, c) for c in commands]
    for e in (1, 7, 12):  # every fix, the spawn's and those of the steps, at the level's noise
        fixed = _env(sensing=Sensing(50.0 * float(u_pos[e]), 0.1 * float(u_head[e]), 2))
        wants = [fixed.reset()] + [_step(fixed, c) for c in commands]
        for out, want in zip(outs, wants, strict=True):
            assert torch.allclose(out["rel_pos"][e], want["rel_pos"][e], rtol=0, atol=1e-3)
            assert torch.allclose(out["rel_heading"][e], want["rel_heading"][e], atol=1e-6)


def test_a_partial_reset_draws_the_new_episodes_delay_and_refills_its_queue():
    env = _env(n=8, action_delay=4, randomize=("action_delay",))
    env.reset()
    for command in _commands(8, 3):
        _step(env, command)
    before = env.runtime_state()["state"]
    mask = torch.zeros(8, 1, dtype=torch.bool)
    mask[2] = mask[5] = True
    env.reset(TensorDict({"_reset": mask}, batch_size=[8]))
    after = env.runtime_state()["state"]
    kept = ~mask[:, 0]
    for key in (DELAY, "queued_heading", "speed"):
        assert torch.equal(after[key][..., kept], before[key][..., kept]), key
    assert torch.equal(after["episode"][mask[:, 0]], torch.tensor([10, 13]))
    spawn = torch.remainder(after["heading"] - after["swarm_heading"] + torch.pi, 2 * torch.pi)
    queued = torch.remainder(after["queued_heading"] + torch.pi, 2 * torch.pi)
    assert torch.allclose(queued[:, mask[:, 0]], spawn[mask[:, 0]].expand(4, 2), atol=1e-5)
    for env_index, episode in ((2, 10), (5, 13)):  # the level episode k draws in any batch
        alone = _env(n=1, first=episode, action_delay=4, randomize=("action_delay",))
        alone.reset()
        assert after[DELAY][env_index] == alone.runtime_state()["state"][DELAY][0]


def test_an_episode_draws_its_levels_whatever_its_batch():
    kw = {
        "action_delay": 4,
        "randomize": ("action_delay", "position_noise"),
        "sensing": Sensing(5.0),
    }
    whole, tail = _env(**kw), _env(n=8, first=8, **kw)
    whole.reset()
    tail.reset()
    a, b = whole.runtime_state()["state"], tail.runtime_state()["state"]
    for key in (DELAY, scale_key("position_noise")):
        assert torch.equal(a[key][8:], b[key])


CASES = [
    (["env.randomize=[roll_rate]"], "env.randomize='roll_rate' is invalid: allowed keys among"),
    (["env.randomize=[wind_speed]"], "env.wind_speed=0.0 is invalid: allowed > 0 to randomize"),
    (
        ["env.randomize=[action_delay,action_delay]", "env.action_delay=2"],
        "env.randomize=['action_delay', 'action_delay'] is invalid: allowed no repeat",
    ),
]


@pytest.mark.parametrize(("argv", "message"), CASES, ids=[" ".join(a) for a, _ in CASES])
def test_a_bad_randomize_is_one_line_exit_2(tmp_path, capsys, argv, message):
    with pytest.raises(SystemExit) as exit_:
        main(["eval", *argv, f"hydra.run.dir={tmp_path / 'run'}"])
    err = capsys.readouterr().err.strip()
    assert exit_.value.code == 2 and message in err and "\n" not in err, err
    assert not (tmp_path / "run").exists()
