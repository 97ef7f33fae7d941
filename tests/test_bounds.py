"""The lower bound on the time to join: exact where the physics has a closed form, and
never beaten by any compliant controller (the laws, the reference, planted strong ones)."""

import copy
import math

import pytest
import torch

from rlctl.envs.build import make_env
from rlctl.evaluate.flight import run_episodes
from rlctl.policies.registry import ControllerContext, make_controller

from .conftest import eval_config
from .planted import planted_policy

CFG = eval_config()


def _episodes(scenario: str, policy, n: int = 64, seed: int = 3):
    env = make_env(CFG.env, CFG.scenario[scenario], num_envs=n, seed=seed)
    return run_episodes(env, policy, zigzag_threshold=5.0).metrics


def _controller(name: str, scenario: str):
    ctx = ControllerContext(CFG.env.limits(), CFG.control, CFG.safeguards, optimal=CFG.optimal)
    if name == "weave":
        return planted_policy("weave", ctx.limits, ctx.control, 0.0)
    return make_controller(name, ctx, 7, CFG.scenario[scenario])


CASES = [
    (scenario, controller)
    for scenario in ("catch_up", "spawn_ahead", "full_trajectory", "turning", "train")
    for controller in ("proportional", "proportional+safeguards", "random+safeguards", "weave")
    if (scenario, controller) != ("train", "weave")  # it never matches the swarm's speed
]


@pytest.mark.parametrize(("scenario", "controller"), CASES)
def test_no_compliant_episode_joins_before_the_bound(scenario, controller):
    m = _episodes(scenario, _controller(controller, scenario))
    ok = m["success"] & m["compliant"]
    assert ok.float().mean() >= 0.5  # enough episodes to check (not a vacuous pass)
    assert (m["time_to_join"][ok] >= m["time_bound"][ok]).all()
    assert (m["time_bound"] >= CFG.env.dt).all()


def test_a_compliant_pursuit_joins_no_sooner_than_the_bound():
    """PURSUIT ignores the constraint; where it happens to keep it (catch-up), the bound holds,
    and where it breaks it (spawn ahead) it beats the bound: the bound is for compliant flight."""
    ahead = _episodes("catch_up", _controller("pursuit", "catch_up"))
    assert ahead["compliant"].all() and ahead["success"].all()
    assert (ahead["time_to_join"] >= ahead["time_bound"]).all()
    behind = _episodes("spawn_ahead", _controller("pursuit", "spawn_ahead"))
    assert not behind["compliant"].any()
    assert (behind["time_to_join"] < behind["time_bound"]).any()


def test_the_mpc_never_beats_the_bound():
    for scenario in ("spawn_ahead", "catch_up"):
        m = _episodes(scenario, _controller("optimal", scenario), n=24)
        ok = m["success"] & m["compliant"]
        assert ok.any()
        assert (m["time_to_join"][ok] >= m["time_bound"][ok]).all()


@pytest.mark.parametrize("along, closing", [(-12000.0, "ahead"), (12000.0, "behind")])
def test_straight_swarm_bound_is_the_closed_form(along, closing):
    """Set point dead ahead: (d0 - r) / (v_max - V_s); dead behind: (d0 - r) / V_s."""
    sc = copy.deepcopy(CFG.scenario["catch_up"])
    sc.along, sc.lateral, sc.offset_max = [along, along], [0.0, 0.0], 0.0
    sc.swarm.curve_radius_min = 1e12
    env = make_env(CFG.env, sc, num_envs=4, seed=0)
    env.reset()
    bound = env.base_env.join_time_bound()
    lim = CFG.env
    rate = lim.v_max - lim.swarm_speed if closing == "ahead" else lim.swarm_speed
    exact = (abs(along) - sc.end_distance) / rate
    assert torch.all(bound >= exact - 1e-3)
    assert torch.all(bound <= math.ceil(exact) + lim.dt)


def test_each_episodes_bound_is_its_own():
    """The bound drops the rows it has settled as it goes: an episode's bound must not
    depend on which others share its batch, and some must settle long before others."""
    env = make_env(CFG.env, CFG.scenario["full_trajectory"], num_envs=40, seed=3)
    env.reset()
    base = env.base_env
    whole = base.join_time_bound()
    assert whole.max() > 2 * whole.min()
    for envs in (slice(0, 1), slice(5, 17), slice(17, 40)):
        assert torch.equal(base.join_time_bound(envs), whole[envs]), envs


def test_a_time_limit_no_controller_can_meet_is_reported(tmp_path, capsys):
    """30 s is too short to lose 10-30 km on the swarm: every episode is certified
    unjoinable, the table says so and the job warns; with the default limit none is."""
    # the job layer (tables, warnings): this test only
    from rlctl.evaluate.job import run_eval

    base = ["scenarios=[spawn_ahead]", "controllers=[proportional]", "episodes=8"]
    base.append("record.episodes=0")
    short = run_eval(eval_config(*base, "scenario.spawn_ahead.max_steps=30"), tmp_path / "a")
    assert short["spawn_ahead"]["proportional"]["unjoinable_episodes"] == 8
    assert "episodes no controller can join in time (certified) | 8 |" in (
        (tmp_path / "a" / "summary.md").read_text()
    )
    assert "warning: spawn_ahead: 8 of 8 episodes cannot be joined" in capsys.readouterr().out
    normal = run_eval(eval_config(*base), tmp_path / "b")
    assert normal["spawn_ahead"]["proportional"]["unjoinable_episodes"] == 0
    assert "no controller can join" not in (tmp_path / "b" / "summary.md").read_text()
