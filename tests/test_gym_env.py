"""The Gymnasium face: API conformance, heading-only variant, seeding, config errors."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rlctl.envs.gym_env  # noqa: F401  (registers rlctl/DroneFormation-v0)
from rlctl.envs.gym_env import DroneFormationGymEnv

ENV_ID = "rlctl/DroneFormation-v0"


@pytest.mark.parametrize("heading_only", [False, True])
def test_check_env(heading_only):
    env = gymnasium.make(ENV_ID, heading_only=heading_only)
    assert env.observation_space == gymnasium.spaces.Box(-1, 1, (5,), np.float32)
    assert env.action_space.shape == ((1,) if heading_only else (2,))
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_rgb_array_frames_show_the_drone_and_its_set_point():
    env = gymnasium.make(ENV_ID, scenario="catch_up", render_mode="rgb_array")
    check_env(env.unwrapped)  # Gymnasium's render checks included
    env.reset(seed=3)
    first = env.render()
    for _ in range(50):
        env.step(np.array([0.3, 1.0], np.float32))
    frame = env.render()
    assert frame.shape == (256, 256, 3) and frame.dtype == np.uint8
    blue, green = (frame == (20, 60, 200)).all(-1), (frame == (30, 160, 60)).all(-1)
    assert blue.any() and green.any()  # the drone and the set point are drawn
    assert not np.array_equal(frame, first)  # it moved
    with pytest.raises(ValueError, match="render_mode='ansi' is invalid"):
        DroneFormationGymEnv(render_mode="ansi")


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


def test_make_vec_steps_the_batched_core_and_matches_the_single_env():
    vec = gymnasium.make_vec(ENV_ID, num_envs=8, scenario="catch_up")
    assert type(vec).__name__ == "DroneFormationVectorEnv"  # the batched core, not 8 envs
    assert vec.observation_space.shape == (8, 5) and vec.action_space.shape == (8, 2)
    actions = np.random.default_rng(0).uniform(-1, 1, (60, 2)).astype(np.float32)
    single = _rollout(gymnasium.make(ENV_ID, scenario="catch_up"), 42, actions)
    obs, info = vec.reset(seed=42)
    trace = [obs[0]]
    for action in actions[: len(single) - 1]:
        obs, reward, terminated, truncated, info = vec.step(np.tile(action, (8, 1)))
        row = [reward[0], info["distance"][0], terminated[0], truncated[0]]
        trace.append(np.concatenate([obs[0], row]))
    np.testing.assert_allclose(np.stack([np.resize(t, 9) for t in trace]), single, atol=1e-5)


def test_the_vector_env_resets_finished_envs_in_the_same_step():
    vec = gymnasium.make_vec(ENV_ID, num_envs=4, scenario="catch_up")
    obs, info = vec.reset(seed=0)
    for _ in range(2000):
        before = info["distance"]
        obs, _, terminated, truncated, info = vec.step(np.tile([0.0, 1.0], (4, 1)))
        if "final_obs" in info:
            break
    done = terminated | truncated
    assert done.any() and (info["_final_obs"] == done).all()
    final = info["final_info"]["distance"][done]
    assert (final < before[done]).all()  # the finished episode's last step closed in
    assert (info["distance"][done] > 1500).all()  # obs and info: the next episode's start


REALISM = {
    "roll_rate": 60.0,
    "wind_speed": 8.0,
    "gust_sigma": 2.0,
    "position_noise": 20.0,
    "heading_noise": 1.0,
    "fix_interval": 3,
    "action_delay": 2,
    "a_brake": 2.0,
    "randomize": ["wind_speed", "gust_sigma", "position_noise", "action_delay"],
}


@pytest.mark.parametrize(
    ("heading_only", "env", "reward"),
    [
        (False, {}, {}),
        (True, {}, {"closing_weight": 0.5}),
        (True, REALISM, {}),
        (False, REALISM, {"violation_penalty": 3.0}),
    ],
)
def test_the_fused_step_is_the_transformed_envs_step_bit_for_bit(heading_only, env, reward):
    """The Gymnasium face steps through ``FusedStep``; the batched TorchRL env of one
    drone, stepped by TorchRL, must give the very same numbers, whatever is switched on."""
    import torch  # only here: the comparison steps the torch core directly

    from rlctl.controllers.safeguards import SAFEGUARD_FLAGS
    from rlctl.envs.gym_env import make_core

    kwargs = {"scenario": "catch_up", "env": env, "reward": reward, "heading_only": heading_only}
    gym_env = DroneFormationGymEnv(**kwargs)
    core = make_core(kwargs["scenario"], env, reward, heading_only, num_envs=1)
    actions = np.random.default_rng(1).uniform(-1, 1, (80, 1 if heading_only else 2))
    for seed in (5, 6):  # a reset after a partly flown episode starts from a fresh state
        obs, info = gym_env.reset(seed=seed)
        core.set_seed(seed)
        td = core.reset()
        np.testing.assert_array_equal(obs, td["observation"][0].clamp(-1, 1).numpy())
        for action in actions[: 80 if seed == 6 else 30].astype(np.float32):
            obs, rew, terminated, truncated, info = gym_env.step(action)
            td["action"] = torch.from_numpy(action).reshape(1, -1)
            td = core.step(td)["next"]
            np.testing.assert_array_equal(obs, td["observation"][0].clamp(-1, 1).numpy())
            assert rew == float(td["reward"]) and info["distance"] == float(td["distance"])
            assert (terminated, truncated) == (bool(td["terminated"]), bool(td["truncated"]))
            for key in SAFEGUARD_FLAGS if heading_only else []:
                assert info[key] == bool(td[key])
            if terminated or truncated:
                break
    assert gym_env.unwrapped._env.base_env._state["step_count"] == td["step_count"][:, 0]


def test_the_compiled_gym_step_flies_the_eager_one():
    """``env={"compile": True}`` compiles the fused step whole: the same episode, to float
    rounding, with the safeguards' flags and the episode's end exactly the eager ones.
    One graph serves every step and reset: a reset lays the state out as a step does."""
    import torch  # only here: dynamo's recompile switch

    actions = np.random.default_rng(2).uniform(-1, 1, (120, 1)).astype(np.float32)
    runs = []
    for compile in (False, True):
        env = DroneFormationGymEnv("catch_up", env={"compile": compile}, heading_only=True)
        env.reset(seed=11)
        trace = [env.step(actions[0])]  # the compiled graph is built here
        with torch._dynamo.config.patch(error_on_recompile=True):
            for action in actions[1:]:
                trace.append(env.step(action))
                if trace[-1][2] or trace[-1][3]:
                    break
            for seed in (12, 13):  # later resets, then steps: no graph built again
                env.reset(seed=seed)
                for action in actions[:5]:
                    env.step(action)
        runs.append(trace)
    eager, compiled = runs
    assert len(eager) == len(compiled) > 50
    for (obs_a, rew_a, *ends_a, info_a), (obs_b, rew_b, *ends_b, info_b) in zip(
        eager, compiled, strict=True
    ):
        np.testing.assert_allclose(obs_a, obs_b, atol=1e-4)
        assert abs(rew_a - rew_b) < 1e-4 and ends_a == ends_b
        assert abs(info_a["distance"] - info_b["distance"]) < 1e-2 + 1e-5 * info_a["distance"]
        for key in ("safeguard_direction", "safeguard_speed", "violation"):
            assert info_a[key] == info_b[key]
    assert any(step[4]["safeguard_speed"] for step in eager)  # the flags carry a signal


@pytest.mark.parametrize(
    ("heading_only", "num_envs", "max_steps", "steps", "env"),
    [  # every env at once, cut at 15 steps; some while others fly on, with realism on
        (False, 6, 15, 40, {}),
        (True, 32, 250, 250, {}),
        (True, 32, 250, 250, {k: v for k, v in REALISM.items() if k != "roll_rate"}),
    ],
)
def test_the_vector_faces_fused_step_and_restart_are_torchrls_step_and_maybe_reset(
    heading_only, num_envs, max_steps, steps, env
):
    """``make_vec`` steps through ``FusedStep`` and restarts ended envs with TorchRL's
    partial reset: the same numbers, bit for bit, as TorchRL's ``step_and_maybe_reset`` on
    the same core, through same-step restarts, the safeguards' flags of the envs flying on
    beside a restart included (a reset zeroes its own)."""
    import torch  # only here: the comparison steps the torch core directly

    from rlctl.controllers.safeguards import SAFEGUARD_FLAGS
    from rlctl.envs.gym_env import make_core

    kwargs = {"scenario": "spawn_ahead", "heading_only": heading_only, "env": env}
    vec = gymnasium.make_vec(ENV_ID, num_envs=num_envs, max_episode_steps=max_steps, **kwargs)
    core = make_core("spawn_ahead", env, None, heading_only, num_envs=num_envs, max_steps=max_steps)
    obs, _ = vec.reset(seed=9)
    core.set_seed(9)
    td = core.reset()
    np.testing.assert_array_equal(obs, td["observation"].clamp(-1, 1).numpy())
    width = 1 if heading_only else 2
    actions = np.random.default_rng(4).uniform(-1, 1, (steps, num_envs, width))
    actions = actions.astype(np.float32) if not heading_only else np.zeros_like(actions, "f4")
    restarted, flown_on_flagged = np.zeros(num_envs, bool), 0
    for action in actions:
        obs, reward, terminated, truncated, info = vec.step(action)
        td["action"] = torch.from_numpy(action)
        stepped, td = core.step_and_maybe_reset(td)
        last = stepped["next"]
        np.testing.assert_array_equal(obs, td["observation"].clamp(-1, 1).numpy())
        np.testing.assert_array_equal(reward, last["reward"].reshape(-1).numpy())
        np.testing.assert_array_equal(terminated, last["terminated"].reshape(-1).numpy())
        np.testing.assert_array_equal(truncated, last["truncated"].reshape(-1).numpy())
        for key in ("distance", "violation", *(SAFEGUARD_FLAGS if heading_only else [])):
            np.testing.assert_array_equal(info[key], td[key].reshape(-1).numpy())
        if "final_obs" in info:
            done = info["_final_obs"]
            final = last["observation"].clamp(-1, 1).numpy()
            np.testing.assert_array_equal(info["final_obs"][done], final[done])
            for key in ("distance", "violation"):
                ended = last[key].reshape(-1).numpy()
                np.testing.assert_array_equal(info["final_info"][key][done], ended[done])
            restarted |= done
            if heading_only:  # flags the rows flying on beside a restart keep
                flown_on_flagged += int(info["safeguard_speed"][~done].sum())
    assert restarted.all()  # every env restarted at least once
    assert flown_on_flagged > 0 or not heading_only


def test_the_compiled_vector_face_restarts_without_compiling_again():
    """``make_vec`` with ``env={"compile": True}``: one graph for every step, partial
    restarts included, flying the eager face's numbers to float rounding while the
    episodes agree (the first restart)."""
    import torch  # only here: dynamo's recompile switch

    faces = [
        gymnasium.make_vec(
            ENV_ID,
            num_envs=32,
            scenario="spawn_ahead",
            heading_only=True,
            max_episode_steps=250,
            env={"compile": compile},
        )
        for compile in (False, True)
    ]
    for face in faces:
        face.reset(seed=9)
    action = np.zeros((32, 1), np.float32)
    for face in faces:
        face.step(action)  # the compiled graph is built here
    restarts = 0
    with torch._dynamo.config.patch(error_on_recompile=True):
        for _ in range(250):
            steps = [face.step(action) for face in faces]
            (eager_obs, *_, eager_info), (compiled_obs, *_) = steps
            if restarts == 0:
                np.testing.assert_allclose(eager_obs, compiled_obs, atol=1e-4)
            restarts += int("final_obs" in eager_info)
    assert restarts >= 3


def test_the_fused_step_refuses_transforms_it_does_not_mirror():
    """A transform chain other than make_env's, or in another order, is refused: the fused
    step would fly other semantics than the transformed env."""
    from torchrl.envs import Compose, TransformedEnv

    from rlctl.envs.fused_step import FusedStep
    from rlctl.envs.gym_env import make_core

    core = make_core("catch_up", None, None, True, num_envs=1)
    swapped = list(core.transform)
    swapped[0], swapped[1] = swapped[1], swapped[0]  # the safeguards after the scaling
    for chain in (swapped, list(core.transform)[:-1]):  # reordered; no reward
        env = TransformedEnv(core.base_env, Compose(*[t.clone() for t in chain]))
        with pytest.raises(ValueError, match="not make_env's, in its order"):
            FusedStep(env)
