"""Gymnasium's vector face over the batched torch core: ``gymnasium.make_vec(
"rlctl/DroneFormation-v0", num_envs=N)`` steps N drones in one torch call, not N envs.

Same observation, action, reward and episode ends as ``DroneFormationGymEnv`` (it is the
same ``make_env``, with a batch of N). Finished envs are reset in the same step
(``AutoresetMode.SAME_STEP``): their last observation and info are in
``info["final_obs"]``/``info["final_info"]``, flagged by ``info["_final_obs"]``. Env i of
seed s flies episodes i, i + N, ... of s: env 0's first episode is the single env's
``reset(seed=s)`` episode. Steps go through ``FusedStep`` as the single env's do (compiled
whole with ``env={"compile": True}``), ended envs restart through TorchRL's partial reset.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from rlctl.controllers.safeguards import SAFEGUARD_FLAGS
from rlctl.envs.fused_step import FusedStep
from rlctl.envs.gym_env import make_core


class DroneFormationVectorEnv(VectorEnv):
    """N drones joining their formations; the keyword arguments are the single env's, and
    ``max_episode_steps`` (Gymnasium's name) ends episodes at k steps if the scenario's
    own limit is not sooner, as ``gymnasium.make(..., max_episode_steps=k)``'s
    ``TimeLimit`` does for the single env."""

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(
        self,
        num_envs: int,
        scenario: str = "train",
        env: dict | None = None,
        reward: dict | None = None,
        heading_only: bool = False,
        render_mode: str | None = None,
        max_episode_steps: int | None = None,
    ):
        if render_mode is not None:  # frames come from the single env (render_mode=...)
            raise ValueError(f"render_mode={render_mode!r} is invalid: allowed None")
        self.render_mode = render_mode
        self.num_envs = num_envs
        self._env = make_core(
            scenario, env, reward, heading_only, num_envs=num_envs, max_steps=max_episode_steps
        )
        self._fused = FusedStep(self._env)
        self._td: dict | None = None  # the last reset's or step's output, ended envs restarted
        self.single_observation_space = spaces.Box(-1.0, 1.0, (5,), np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (1 if heading_only else 2,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """(observations [N, 5], info); ``seed`` restarts the episode streams of that seed
        (a list of seeds: its first, since one seed numbers every env's episodes)."""
        if isinstance(seed, list | tuple):
            seed = seed[0]
        super().reset(seed=seed)
        if seed is None and self._td is None:
            seed = int(self.np_random.integers(2**63))  # as the single env: entropy-seeded
        if seed is not None:
            self._env.set_seed(seed)
        self._td = self._fused.start(self._env.reset())
        return self._obs(self._td), self._info(self._td)

    def step(self, actions):
        """(observations, rewards, terminated, truncated, info), each batched over N."""
        if self._td is None:
            raise RuntimeError("call reset() before step()")
        actions = np.clip(np.asarray(actions, dtype=np.float32), -1.0, 1.0)
        last = self._fused(self._td, torch.from_numpy(actions).reshape(self.num_envs, -1))
        ended = (last["terminated"] | last["truncated"]).reshape(-1)
        self._td = self._fused.restart(last, ended)
        done = ended.numpy()
        info = self._info(self._td)
        if done.any():  # dense arrays (rows of the envs not done are unused), masked by done
            info["final_obs"] = self._obs(last)
            info["_final_obs"] = done
            info["final_info"] = self._info(last, done)
            info["_final_info"] = done
        return (
            self._obs(self._td),
            last["reward"].reshape(-1).numpy().astype(np.float64),
            last["terminated"].reshape(-1).numpy(),
            last["truncated"].reshape(-1).numpy(),
            info,
        )

    @staticmethod
    def _obs(td) -> np.ndarray:
        return np.clip(td["observation"].numpy(), -1.0, 1.0).astype(np.float32)

    def _info(self, td, valid: np.ndarray | None = None) -> dict[str, Any]:
        info = {
            "distance": td["distance"].reshape(-1).numpy().astype(np.float64),
            "violation": td["violation"].reshape(-1).numpy(),
        }
        for key in SAFEGUARD_FLAGS:
            if key in td:
                info[key] = td[key].reshape(-1).numpy()
        valid = np.ones(self.num_envs, dtype=bool) if valid is None else valid
        return {**info, **{f"_{k}": valid for k in info}}
