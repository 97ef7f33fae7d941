"""Stable-Baselines3 on the batched core: ``SB3VecEnv(num_envs=N)`` is an SB3 ``VecEnv``
over ``DroneFormationVectorEnv`` (one torch call steps N drones), so ``PPO("MlpPolicy",
SB3VecEnv(num_envs=64))`` trains without SB3's one-env-per-slot ``DummyVecEnv``.

SB3 has no adapter for Gymnasium's ``VectorEnv``; this one maps the two conventions, which
agree on the essential: a finished env is reset in the same step. SB3's ``done`` is
``terminated or truncated``, the last observation goes to ``info["terminal_observation"]`` and
``info["TimeLimit.truncated"]`` says the episode was cut rather than ended (SB3 bootstraps
those; the env's ``truncated`` includes flying past ``max_distance``, not only the time
limit). Needs the ``sb3`` extra (``pip install rlctl[sb3]``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv

from rlctl.envs.gym_vector import DroneFormationVectorEnv


class SB3VecEnv(VecEnv):
    """N drones as one SB3 ``VecEnv``; keyword arguments are ``DroneFormationVectorEnv``'s."""

    def __init__(self, num_envs: int, **kwargs: Any):
        self.vector_env = DroneFormationVectorEnv(num_envs, **kwargs)
        self.render_mode = None  # frames: the single env's render_mode="rgb_array"
        space = self.vector_env
        super().__init__(num_envs, space.single_observation_space, space.single_action_space)
        self._actions: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        """SB3 reset: observations only; a seed set by ``seed(s)`` numbers the episodes
        (``set_options`` is unused: the env takes no reset options)."""
        seed = self._seeds[0]  # one seed numbers every env's episodes (as make_vec)
        obs, info = self.vector_env.reset(seed=seed)
        self.reset_infos = self._split(info, np.ones(self.num_envs, dtype=bool))
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        """(observations, rewards, dones, infos) in SB3's convention (module docstring)."""
        obs, rewards, terminated, truncated, info = self.vector_env.step(self._actions)
        dones = terminated | truncated
        infos = self._split(info, np.ones(self.num_envs, dtype=bool))
        if dones.any():
            finals = self._split(info["final_info"], dones)
            for i in np.flatnonzero(dones):  # env i reset in the same step: its new start
                self.reset_infos[i] = infos[i]
                infos[i] = finals[i]
                infos[i]["terminal_observation"] = info["final_obs"][i]
                infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return obs, rewards.astype(np.float32), dones, infos

    def _split(self, info: dict, rows: np.ndarray) -> list[dict]:
        """Gymnasium's batched info (``key`` and its ``_key`` mask) -> one dict per env: the
        per-env values only (``final_obs`` and ``final_info`` are read by ``step_wait``)."""
        keys = [k for k in info if not k.startswith("_") and np.ndim(info[k]) == 1]
        return [{k: info[k][i].item() for k in keys} if rows[i] else {} for i in range(len(rows))]

    def close(self) -> None:
        self.vector_env.close()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        """This adapter's attribute (``render_mode``, ``metadata``, ...), once per env asked
        for: the envs share one core, so they share every attribute."""
        return [getattr(self, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        raise AttributeError(f"{attr_name}: the {self.num_envs} envs share one core")

    def env_method(self, method_name: str, *args, indices=None, **kwargs) -> list[Any]:
        raise AttributeError(f"{method_name}: the {self.num_envs} envs share one core")

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._get_indices(indices))
