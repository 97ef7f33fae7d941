"""The Gymnasium face with the tools users already have: SB3 (single env, ``make_vec_env``,
and the batched core through ``SB3VecEnv``) and Gymnasium's ``RecordVideo``."""

import gymnasium
import imageio.v3 as iio
import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecMonitor

import rlctl.envs.gym_env  # noqa: F401  (registers rlctl/DroneFormation-v0)
from rlctl.envs.sb3_vec import SB3VecEnv

ENV_ID = "rlctl/DroneFormation-v0"
SHORT = 12  # a 12-step time limit: episodes end often, so the done paths are exercised


def test_sb3_trains_on_the_registered_id_and_on_make_vec_env():
    model = PPO("MlpPolicy", ENV_ID, n_steps=32, batch_size=32, n_epochs=1, seed=0)
    model.learn(64)
    assert model.num_timesteps == 64
    vec = make_vec_env(ENV_ID, n_envs=2, seed=0, env_kwargs={"max_episode_steps": SHORT})
    model = PPO("MlpPolicy", vec, n_steps=32, batch_size=32, n_epochs=1, seed=0)
    model.learn(128)
    assert len(model.ep_info_buffer) >= 8  # make_vec_env's Monitor saw the 12-step episodes


def test_sb3_vec_env_steps_the_batched_core_with_sb3s_episode_ends():
    sb3 = SB3VecEnv(num_envs=6, scenario="catch_up", max_episode_steps=SHORT)
    gym_vec = gymnasium.make_vec(ENV_ID, num_envs=6, scenario="catch_up", max_episode_steps=SHORT)
    sb3.seed(5)
    obs = sb3.reset()
    expected, _ = gym_vec.reset(seed=5)
    np.testing.assert_array_equal(obs, expected)
    actions = np.random.default_rng(0).uniform(-1, 1, (30, 6, 2)).astype(np.float32)
    ended = 0
    for action in actions:
        obs, rewards, dones, infos = sb3.step(action)
        g_obs, g_rew, term, trunc, g_info = gym_vec.step(action)
        np.testing.assert_array_equal(obs, g_obs)
        np.testing.assert_allclose(rewards, g_rew, rtol=1e-6)
        np.testing.assert_array_equal(dones, term | trunc)
        for i in np.flatnonzero(dones):
            ended += 1
            np.testing.assert_array_equal(infos[i]["terminal_observation"], g_info["final_obs"][i])
            assert trunc[i] and not term[i]  # catch_up cannot be joined in 12 steps
            assert infos[i]["TimeLimit.truncated"] is True  # cut: SB3 bootstraps
            assert infos[i]["distance"] == g_info["final_info"]["distance"][i]
        for i in np.flatnonzero(~dones):
            assert "terminal_observation" not in infos[i]
            assert infos[i]["distance"] == g_info["distance"][i]
    assert ended >= 6 * 2  # every env finished at least two 12-step episodes


def test_a_joined_episode_is_not_marked_as_cut_and_the_reset_info_is_the_new_start(
    monkeypatch,
):
    """SB3 must not bootstrap past a join: relabel env 0's end as one (terminated)."""
    sb3 = SB3VecEnv(num_envs=2, scenario="catch_up", max_episode_steps=SHORT)
    real_step, seen = sb3.vector_env.step, {}

    def env_0_joins(actions):
        obs, rewards, terminated, truncated, info = real_step(actions)
        terminated, truncated = terminated.copy(), truncated.copy()
        terminated[0], truncated[0] = truncated[0], False
        seen["info"] = info
        return obs, rewards, terminated, truncated, info

    monkeypatch.setattr(sb3.vector_env, "step", env_0_joins)
    sb3.reset()
    for _ in range(SHORT):
        _, _, dones, infos = sb3.step(np.zeros((2, 2), np.float32))
    assert dones.all()
    assert infos[0]["TimeLimit.truncated"] is False and infos[1]["TimeLimit.truncated"] is True
    for i in range(2):  # the next episode's start, not the finished one's end
        assert sb3.reset_infos[i]["distance"] == seen["info"]["distance"][i]
        assert sb3.reset_infos[i]["distance"] != infos[i]["distance"]


def test_sb3_ppo_trains_on_the_batched_core():
    env = VecMonitor(SB3VecEnv(num_envs=16, heading_only=True, max_episode_steps=SHORT))
    model = PPO("MlpPolicy", env, n_steps=16, batch_size=64, n_epochs=1, seed=0)
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(512)
    assert model.num_timesteps == 512
    assert len(model.ep_info_buffer) >= 32  # VecMonitor counted the episode ends
    assert {info["l"] for info in model.ep_info_buffer} == {SHORT}  # each cut at the limit
    assert any(not p.equal(q) for p, q in zip(before, model.policy.parameters(), strict=True))
    action, _ = model.predict(env.reset(), deterministic=True)
    assert action.shape == (16, 1)


def test_gymnasium_record_video_writes_the_episode(tmp_path):
    env = gymnasium.make(
        ENV_ID, scenario="catch_up", render_mode="rgb_array", max_episode_steps=SHORT
    )
    env = gymnasium.wrappers.RecordVideo(
        env, str(tmp_path / "videos"), episode_trigger=lambda k: True
    )
    env.reset(seed=1)
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(np.array([0.5, 1.0], np.float32))
        done = terminated or truncated
    env.close()
    (video,) = (tmp_path / "videos").glob("*.mp4")
    frames = iio.imread(video)
    # reset + 12 steps are 13 frames; the MP4 read back may lose the last one to rounding
    assert SHORT <= frames.shape[0] <= SHORT + 1 and frames.shape[1:] == (256, 256, 3)
    assert not np.array_equal(frames[0], frames[-1])
