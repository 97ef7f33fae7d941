"""The Gymnasium face: API conformance, heading-only variant, seeding, config errors."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rlctl.envs.gym_env  # noqa: F401  (registers rlctl/DroneFormation-v0)

ENV_ID = "rlctl/DroneFormation-v0"


@pytest.mark.parametrize("heading_only", [False, True])
def test_check_env(heading_only):
    env = gymnasium.make(ENV_ID, heading_only=heading_only)
    assert env.observation_space == gymnasium.spaces.Box(-1, 1, (5,), np.float32)
    assert env.action_space.shape == ((1,) if heading_only else (2,))
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_step_info_and_types():
    env = gymnasium.make(ENV_ID, heading_only=True)
    obs, info = env.reset(seed=3)
    assert obs.dtype == np.float32 and obs.shape == (5,)
    obs, reward, terminated, truncated, info = env.step(np.zeros(1, np.float32))
    assert isinstance(reward, float) and reward < 0
    assert isinstance(terminated, bool) and isinstance(truncated, bool)
    assert {"distance", "violation", "safeguard_direction"} <= info.keys()


def _rollout(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    trace = [obs]
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(action)
        trace.append(np.concatenate([obs, [reward, info["distance"], terminated, truncated]]))
        if terminated or truncated:
            break
    return np.stack([np.resize(t, 9) for t in trace])


def test_same_seed_same_trajectory():
    actions = np.random.default_rng(0).uniform(-1, 1, (60, 2)).astype(np.float32)
    a, b = gymnasium.make(ENV_ID), gymnasium.make(ENV_ID)
    first = _rollout(a, 42, actions)
    _rollout(a, 7, actions)  # advance the generator in between
    np.testing.assert_array_equal(first, _rollout(a, 42, actions))
    np.testing.assert_array_equal(first, _rollout(b, 42, actions))
    assert not np.array_equal(first[0], _rollout(a, 43, actions)[0])


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        ({"env": {"v_min": 300}}, "env.v_min"),
        ({"env": {"dt": -1.0}}, "env.dt"),
        ({"env": {"v_mn": 80}}, "env.v_mn"),
        ({"env": {"v_min": "fast"}}, "env.v_min"),
        ({"env": {"num_envs": 4}}, "env.num_envs"),
        ({"reward": {"distance_wieght": 2.0}}, "reward.distance_wieght"),
        ({"scenario": "nowhere"}, "scenario"),
        ({"env": {"a_lat_max": 5.0}}, "scenario.train.swarm.turn_radius"),
    ],
)
def test_bad_config_raises_value_error(kwargs, key):
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        gymnasium.make(ENV_ID, **kwargs)


def test_overrides_reach_the_core():
    env = gymnasium.make(ENV_ID, scenario="catch_up", env={"v_max": 180.0}, reward={})
    core = env.unwrapped._env.base_env
    assert core.limits.v_max == 180.0 and core.scenario.name == "catch_up"
