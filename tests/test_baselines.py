"""The baselines reproduce the paper qualitatively; the safeguards guarantee joining."""

import pytest
import torch

from rlctl.envs.build import make_env
from rlctl.evaluate.flight import run_episodes
from rlctl.evaluate.report import summarize
from rlctl.evaluate.runner import evaluate
from rlctl.policies.registry import ControllerContext, make_controller
from rlctl.schema.control import SafeguardSpec

from .conftest import eval_config


@pytest.fixture(scope="module")
def summary():
    cfg = eval_config(
        "episodes=48",
        "scenarios=[catch_up,close_up,spawn_ahead,full_trajectory,out_of_domain]",
        "controllers=[proportional,pursuit,random+safeguards]",
        "record.episodes=0",
    )
    rows, _ = evaluate(cfg)
    return cfg, summarize(rows)


def test_spawn_ahead_pursuit_breaks_the_constraint_proportional_does_not(summary):
    cfg, s = summary
    env = cfg.env
    assert not s["spawn_ahead"]["pursuit"]["compliant"]
    prop = s["spawn_ahead"]["proportional"]
    assert prop["compliant"] and prop["success_rate"] == 1.0
    # flies straight at minimum speed, then the exponential final approach costs a bit
    assert 0.7 * (env.swarm_speed - env.v_min) < prop["mean_approach_speed"]
    assert prop["mean_approach_speed"] <= env.swarm_speed - env.v_min + 1.0


def test_catch_up_both_compliant_near_v_max_minus_v_swarm(summary):
    cfg, s = summary
    bound = cfg.env.v_max - cfg.env.swarm_speed
    for name in ("proportional", "pursuit"):
        entry = s["catch_up"][name]
        assert entry["compliant"] and entry["success_rate"] == 1.0
        assert 0.7 * bound < entry["mean_approach_speed"] <= bound + 1.0


def test_close_up_proportional_ends_within_5_m():
    cfg = eval_config("episodes=50", "scenarios=[close_up]", "controllers=[proportional]")
    sc = cfg.scenario["close_up"]
    env = make_env(cfg.env, sc, num_envs=50, seed=1)
    policy = make_controller(
        "proportional", ControllerContext(env.base_env.limits, cfg.control, cfg.safeguards)
    )
    batch = run_episodes(env, policy, zigzag_threshold=5.0)
    assert batch.metrics["success"].all()
    assert (batch.metrics["final_distance"] < 5.0).all()


@pytest.mark.parametrize("controller", ["proportional+safeguards", "random+safeguards"])
def test_the_handoff_gain_sets_the_final_approach_alone(controller):
    """Inside handoff_distance the safeguards fly PROPORTIONAL at handoff_gain: at the tuned
    0.3 a 5 m join takes PROPORTIONAL's time, at the default (gain, 0.01) ten times more."""
    worst = {}
    for gain in ("null", "0.3"):
        cfg = eval_config(
            "episodes=16",
            "scenarios=[close_up]",
            f"controllers=[{controller},proportional]",
            f"safeguards.handoff_gain={gain}",
            "record.episodes=0",
        )
        s = summarize(evaluate(cfg)[0])["close_up"]
        assert s[controller]["success_rate"] == 1.0 and s[controller]["compliant"]
        worst[gain] = s[controller]["worst_time_to_join"]
        plain = s["proportional"]["worst_time_to_join"]
    assert worst["0.3"] <= plain + 1.0 < worst["null"] / 5


def test_random_with_safeguards_joins_every_episode_compliantly(summary):
    _, s = summary
    for scenario, by_controller in s.items():
        entry = by_controller["random+safeguards"]
        assert entry["success_rate"] == 1.0, scenario
        assert entry["violating_episodes"] == 0, scenario


def test_safeguard_transform_and_wrapper_agree():
    """The env transform and the controller wrapper run the same rules."""
    cfg = eval_config()
    sc = cfg.scenario["spawn_ahead"]
    spec = SafeguardSpec()
    wrapped_env = make_env(cfg.env, sc, num_envs=32, seed=5)
    guarded_env = make_env(cfg.env, sc, num_envs=32, seed=5, safeguards=spec)
    lim = wrapped_env.base_env.limits
    wrapper = make_controller("pursuit+safeguards", ControllerContext(lim, cfg.control, spec))
    raw = make_controller("pursuit", ControllerContext(lim, cfg.control, spec))
    a, b = wrapped_env.reset(), guarded_env.reset()
    for _ in range(50):
        a = wrapped_env.step(wrapper(a))["next"]
        b = guarded_env.step(raw(b))["next"]
    assert torch.allclose(a["drone_pos"], b["drone_pos"], atol=1e-2)
    assert not b["violation"].any()
