"""The batched simulator: specs, resets, determinism, physical limits, frames."""

import math

import torch
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs

from rlctl.envs.build import make_env
from rlctl.schema.control import SafeguardSpec
from rlctl.sim.observation import formation_observation
from rlctl.sim.physics import FlightLimits, advance_swarm, step_limits

from .conftest import eval_config


def _env(cfg, scenario="train", n=64, seed=0, **kw):
    return make_env(cfg.env, cfg.scenario[scenario], num_envs=n, seed=seed, **kw)


def test_specs_pass_for_both_action_variants(cfg):
    full = _env(cfg)
    check_env_specs(full)
    assert full.action_spec.shape == (64, 2)
    heading = _env(cfg, safeguards=SafeguardSpec(), heading_only=True)
    check_env_specs(heading)
    assert heading.action_spec.shape == (64, 1)
    obs = full.reset()["observation"]
    assert obs.shape == (64, 5) and obs.abs().max() <= 1.0


def test_same_seed_same_rollout_other_seed_differs(cfg):
    a = _env(cfg, seed=3).rollout(40, break_when_any_done=False)
    b = _env(cfg, seed=3).rollout(40, break_when_any_done=False)
    c = _env(cfg, seed=4).rollout(40, break_when_any_done=False)
    # rollout without a policy samples actions from the spec: seed the global RNG alike
    assert torch.equal(a["observation"][:, 0], b["observation"][:, 0])
    assert not torch.equal(a["observation"][:, 0], c["observation"][:, 0])


def test_partial_reset_only_touches_masked_envs(cfg):
    env = _env(cfg, n=8)
    td = env.reset()
    td["action"] = torch.zeros(8, 2)
    before = env.step(td)["next"]
    mask = torch.tensor([True, False] * 4)
    reset = env.reset(TensorDict({"_reset": mask.unsqueeze(-1)}, batch_size=[8]))
    assert (reset["step_count"][mask] == 0).all()
    # TorchRL's convention: callers merge the reset entries into their running tensordict
    td = before.clone()
    for key in ("rel_pos", "rel_heading", "speed", "set_velocity"):
        td[key] = torch.where(mask.view(8, *[1] * (td[key].dim() - 1)), reset[key], td[key])
    td["action"] = torch.zeros(8, 2)
    after = env.step(td)["next"]
    kept = ~mask
    assert (after["step_count"][kept] == 2).all() and (after["step_count"][mask] == 1).all()
    moved = (after["drone_pos"] - before["drone_pos"]).norm(dim=-1)
    assert (moved[kept] <= env.base_env.limits.v_max * 1.01).all()
    assert (moved[mask] > 1000).all()  # respawned elsewhere


def test_random_actions_never_exceed_limits(cfg):
    env = _env(cfg, n=256)
    lim = env.base_env.limits
    td = env.reset()
    gen = torch.Generator().manual_seed(0)
    for _ in range(60):
        # bang-bang commands: the hardest on the limits
        td["action"] = torch.randint(0, 2, (256, 2), generator=gen).float() * 2 - 1
        prev_speed = td["speed"]
        td = env.step(td)["next"]
        speed = td["speed"]
        assert speed.min() >= lim.v_min - 1e-4 and speed.max() <= lim.v_max + 1e-4
        assert td["accel"].abs().max() <= lim.a_max + 1e-3
        lateral = td["turn_rate"].abs() * torch.minimum(prev_speed, speed)
        assert lateral.max() <= lim.a_lat_max * (1 + 1e-4)


def test_step_limits_clamps_each_substep():
    lim = FlightLimits()
    heading = torch.zeros(3)
    speed = torch.tensor([70.0, 140.0, 200.0])
    new_h, new_v, turn = step_limits(
        heading, speed, torch.full((3,), 3.0), torch.full((3,), 1e4), lim, 0.2
    )
    assert torch.allclose(new_v, (speed + 2.0).clamp(max=200.0))
    assert torch.allclose(turn, lim.a_lat_max * 0.2 / torch.maximum(speed, new_v))


def test_flying_against_the_swarm_sets_violation(cfg):
    env = _env(cfg, "catch_up", n=16)
    td = env.reset()
    td["action"] = torch.tensor([[1.0, 0.0]]).expand(16, 2)  # heading pi relative to swarm
    seen = torch.zeros(16, dtype=torch.bool)
    for _ in range(20):
        td = env.step(td)["next"]
        seen |= td["violation"].squeeze(-1)
        td["action"] = torch.tensor([[1.0, 0.0]]).expand(16, 2)
    assert seen.all()
    assert (td["reward"] < -5).all()  # the violation penalty dominates the step reward


def test_swarm_arc_is_exact():
    x, y, heading = torch.zeros(1), torch.zeros(1), torch.zeros(1)
    rate = torch.tensor([140.0 / 3000.0])
    period = 2 * math.pi / rate.item()
    steps = 1000
    for _ in range(steps):
        x, y, heading = advance_swarm(x, y, heading, rate, 140.0, period / steps)
    assert torch.hypot(x, y) < 1e-2 * 3000  # a full circle comes back
    assert torch.allclose(heading, torch.tensor([2 * math.pi]), atol=1e-4)


def test_set_point_rides_on_the_formation_offset():
    cfg = eval_config()
    env = _env(cfg, "full_trajectory", n=32)
    td = env.reset()
    offset = (td["set_pos"] - td["swarm_pos"]).norm(dim=-1)
    for _ in range(200):
        td["action"] = torch.zeros(32, 2)
        td = env.step(td)["next"]
    assert torch.allclose((td["set_pos"] - td["swarm_pos"]).norm(dim=-1), offset, atol=1e-2)
    assert (td["swarm_heading"] - env.reset()["swarm_heading"]).abs().max() > 0.1  # it turned


def test_observation_is_the_papers_five_values():
    rel_pos = torch.tensor([[1000.0, 0.0], [0.0, -2000.0], [0.0, 0.0]])
    rel_heading = torch.tensor([0.0, math.pi / 2, -0.3])
    obs = formation_observation(rel_pos, rel_heading, 5000.0)
    # drone 1 km ahead, flying with the swarm: set point straight behind in the drone frame
    assert torch.allclose(obs[0], torch.tensor([-1.0, 0.0, 1000 / 6000, 1.0, 0.0]), atol=1e-6)
    # drone 2 km right of the set point heading left (90 deg): set point straight ahead
    assert torch.allclose(obs[1, :2], torch.tensor([1.0, 0.0]), atol=1e-6)
    assert torch.allclose(obs[1, 3:], torch.tensor([0.0, -1.0]), atol=1e-6)
    assert obs[2, 2] == 0 and obs.abs().max() <= 1


def test_closing_term_pays_the_distance_closed(cfg):
    from dataclasses import replace

    plain = _env(cfg, "spawn_ahead", n=16, seed=2)
    shaped = _env(cfg, "spawn_ahead", n=16, seed=2, reward=replace(cfg.reward, closing_weight=1.0))
    a, b = plain.reset(), shaped.reset()
    action = torch.tensor([[0.0, -1.0]]).expand(16, 2)  # straight at v_min: closing ~ V_s - v
    a["action"], b["action"] = action, action
    a, b = plain.step(a), shaped.step(b)
    closed = a["distance"] - a["next", "distance"]
    extra = (b["next", "reward"] - a["next", "reward"]).squeeze(-1)
    assert torch.allclose(extra, closed / (cfg.env.swarm_speed * cfg.env.dt), atol=1e-5)
    assert closed.abs().max() > 10  # a real signal, not a rounding error


def test_compiled_step_matches_eager(cfg):
    """``env.compile`` (the fast path of experiments/benchmark_env.py) flies the same physics."""
    from dataclasses import replace

    envs = [
        make_env(replace(cfg.env, compile=c), cfg.scenario["train"], num_envs=256, seed=5)
        for c in (False, True)
    ]
    tds = [env.reset() for env in envs]
    gen = torch.Generator().manual_seed(0)
    for _ in range(30):
        action = 2 * torch.rand(256, 2, generator=gen) - 1
        for i, env in enumerate(envs):
            tds[i]["action"] = action
            tds[i] = env.step(tds[i])["next"]
        eager, compiled = tds
        assert torch.allclose(eager["observation"], compiled["observation"], atol=1e-4)
        assert torch.allclose(eager["drone_pos"], compiled["drone_pos"], rtol=1e-5, atol=1e-2)
        assert torch.equal(eager["violation"], compiled["violation"])
        assert torch.equal(eager["done"], compiled["done"])
        assert torch.allclose(eager["reward"], compiled["reward"], atol=1e-4)
