"""Gymnasium face of the formation env: one drone, numpy in and out, same torch core.

Registered as ``rlctl/DroneFormation-v0`` when this module is imported::

    env = gymnasium.make("rlctl.envs.gym_env:rlctl/DroneFormation-v0", scenario="catch_up")

Inside it is ``make_env(...)`` with a batch of one, so the observation ([-1, 1]^5), the
action ([-1, 1]^2, or ^1 with ``heading_only``), the reward and the episode ends are exactly
those of the batched TorchRL env. Resets go through that env, steps through its
``FusedStep`` (``rlctl.envs.fused_step``): the same functions without TorchRL's per-step
bookkeeping. With ``env={"compile": True}`` the whole step is one compiled graph, 7x the
eager face, after a first compilation of seconds.
"""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
import torch
from gymnasium import spaces
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from rlctl.controllers.safeguards import SAFEGUARD_FLAGS
from rlctl.envs.build import make_env
from rlctl.envs.formation import flown_rel_heading, true_rel_pos
from rlctl.envs.fused_step import FusedStep
from rlctl.envs.render import draw_frame
from rlctl.schema.checks import ConfigError, require
from rlctl.schema.control import SafeguardSpec
from rlctl.schema.env import EnvSpec, RewardSpec, validate_env, validate_scenario
from rlctl.sim.scenario import ScenarioSpec

SCENARIO_DIR = Path(__file__).resolve().parent.parent / "conf" / "scenario"


def _structured(schema: type, key: str, values: dict | None):
    """``values`` merged over the ``schema`` defaults; unknown keys and bad types name ``key``."""
    values = dict(values or {})
    known = [f.name for f in fields(schema)]
    for name in values:
        if name not in known:
            raise ConfigError(f"{key}.{name} is not a known key: allowed {known}")
    try:
        return OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(schema), values))
    except OmegaConfBaseException as err:
        raise ConfigError(f"{key}.{err.full_key}: {err.msg}") from err


def load_scenario(name: str) -> ScenarioSpec:
    """The scenario ``rlctl/conf/scenario/<name>.yaml`` as a ``ScenarioSpec``."""
    path = SCENARIO_DIR / f"{name}.yaml"
    if not path.is_file():
        known = sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml"))
        raise ConfigError(f"scenario={name!r} is invalid: allowed one of {known}")
    cfg = OmegaConf.load(path)
    cfg.pop("defaults", None)
    return _structured(ScenarioSpec, f"scenario.{name}", OmegaConf.to_container(cfg))


def make_core(
    scenario: str,
    env: dict | None,
    reward: dict | None,
    heading_only: bool,
    *,
    num_envs: int,
    max_steps: int | None = None,
):
    """The batched TorchRL env behind both Gymnasium faces, its config checked first;
    ``max_steps`` shortens the scenario's time limit (control steps), as a ``TimeLimit``
    wrapper on the single env would: episodes end at the smaller of the two."""
    env_spec: EnvSpec = _structured(EnvSpec, "env", env)
    validate_env(env_spec)
    sc = load_scenario(scenario)
    if max_steps is not None:
        require(max_steps >= 1, "max_episode_steps", max_steps, ">= 1 or None")
        sc.max_steps = min(max_steps, sc.max_steps or env_spec.max_steps)
    validate_scenario(f"scenario.{scenario}", sc, env_spec)
    return make_env(
        env_spec,
        sc,
        num_envs=num_envs,
        reward=_structured(RewardSpec, "reward", reward),
        safeguards=SafeguardSpec() if heading_only else None,
        heading_only=heading_only,
    )


class DroneFormationGymEnv(gymnasium.Env):
    """A single drone joining its formation; see the module docstring.

    ``env`` / ``reward`` override fields of ``EnvSpec`` / ``RewardSpec`` (a batch of one).
    ``heading_only`` exposes a heading action and puts the safeguards on the action
    path (the speed then comes from the speed safeguard). Actions are clipped to the action
    space. ``reset(seed=s)`` restarts the episode stream of seed s, so a seed fixes the episode.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        scenario: str = "train",
        env: dict | None = None,
        reward: dict | None = None,
        heading_only: bool = False,
        render_mode: str | None = None,
    ):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode={render_mode!r} is invalid: allowed None, 'rgb_array'")
        self.render_mode = render_mode
        self._trail: list[np.ndarray] = []  # the flown path, kept only to be rendered
        self._env = make_core(scenario, env, reward, heading_only, num_envs=1)
        self._fused = FusedStep(self._env)
        self._td: dict | None = None  # the last reset's or step's output
        self.observation_space = spaces.Box(-1.0, 1.0, (5,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (1 if heading_only else 2,), np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Gymnasium ``reset``: (observation, info).

        ``info`` holds ``distance`` (m, to the set position), ``violation`` and any safeguard flags.
        """
        super().reset(seed=seed)
        if seed is None and self._td is None:
            # Unseeded first reset: draw from Gymnasium's entropy-seeded np_random, so that
            # unseeded copies (e.g. in a vector env) do not all fly the same episodes.
            seed = int(self.np_random.integers(2**63))
        if seed is not None:
            self._env.set_seed(seed)
        self._td = self._fused.start(self._env.reset())
        self._trail = [self._rel_pos()] if self.render_mode is not None else []
        return self._obs(), self._info()

    def step(self, action):
        """Gymnasium ``step``: (observation, reward, terminated, truncated, info).

        ``action`` is clipped to the action space; ``terminated`` means the drone joined, and
        ``truncated`` the time limit or ``max_distance``. ``info`` is as in ``reset``.
        """
        if self._td is None:
            raise RuntimeError("call reset() before step()")
        action = np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0)
        td = self._td = self._fused(self._td, torch.from_numpy(action).reshape(1, -1))
        if self.render_mode is not None:
            self._trail.append(self._rel_pos())
        return (
            self._obs(),
            float(td["reward"]),
            bool(td["terminated"]),
            bool(td["truncated"]),
            self._info(),
        )

    def render(self) -> np.ndarray | None:
        """With ``render_mode="rgb_array"``: a [256, 256, 3] uint8 top-down frame in the
        swarm's frame (``rlctl.envs.render``); None otherwise."""
        if self.render_mode != "rgb_array" or self._td is None:
            return None
        return draw_frame(np.stack(self._trail), float(flown_rel_heading(self._td)[0]))

    def _rel_pos(self) -> np.ndarray:
        """The flown position relative to the set point for the trail (not a sensed fix)."""
        return true_rel_pos(self._td)[0].numpy().astype(np.float64)

    def _obs(self) -> np.ndarray:
        # Clip the float rounding of the unit vector (|x| = 1 + 1e-7) back into the space.
        return np.clip(self._td["observation"][0].numpy(), -1.0, 1.0).astype(np.float32)

    def _info(self) -> dict[str, Any]:
        td = self._td
        info = {"distance": float(td["distance"]), "violation": bool(td["violation"])}
        for key in SAFEGUARD_FLAGS:
            if key in td:
                info[key] = bool(td[key])
        return info


ENV_ID = "rlctl/DroneFormation-v0"
# Gymnasium's convention: the module that defines an env registers it, so that
# ``gymnasium.make("rlctl.envs.gym_env:rlctl/DroneFormation-v0")`` imports and finds it.
if ENV_ID not in gymnasium.registry:
    gymnasium.register(
        id=ENV_ID,
        entry_point="rlctl.envs.gym_env:DroneFormationGymEnv",
        vector_entry_point="rlctl.envs.gym_vector:DroneFormationVectorEnv",
    )
