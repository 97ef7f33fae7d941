"""Compose the RL environment from config: base physics env + TorchRL transforms."""

from __future__ import annotations

import torch
from torchrl.envs import ActionScaling, Compose, TransformedEnv

from rlctl.envs.formation import DroneFormationEnv
from rlctl.envs.transforms import (
    FormationObservation,
    FormationReward,
    HeadingOnlyAction,
    SafeguardTransform,
)
from rlctl.schema.control import ControlSpec, SafeguardSpec
from rlctl.schema.env import EnvSpec, RewardSpec
from rlctl.sim.airframe import JSBSimAirframe
from rlctl.sim.scenario import ScenarioSpec


def make_env(
    env: EnvSpec,
    scenario: ScenarioSpec,
    *,
    num_envs: int,
    seed: int = 0,
    first_episode: int = 0,
    reward: RewardSpec | None = None,
    safeguards: SafeguardSpec | None = None,
    control: ControlSpec | None = None,
    heading_only: bool = False,
    device: torch.device | str = "cpu",
) -> TransformedEnv:
    """The env every policy sees: observation in [-1, 1]^5, action in [-1, 1]^2 (or ^1).

    Env ``i`` flies episodes ``first_episode + i, + num_envs, ...`` of ``seed``: an episode
    is the same whatever the batch it runs in (``rlctl.sim.random``).
    ``safeguards`` puts the safeguards on the action path (the trained heading-only variant);
    ``heading_only`` exposes a heading action, the speed then comes from the speed safeguard.
    ``device``: where the simulation's tensors live (the transforms follow them).
    """
    limits = env.limits()
    reward = reward or RewardSpec()
    base = DroneFormationEnv(
        limits,
        scenario,
        num_envs,
        env.max_steps,
        seed,
        device=device,
        compile_step=env.compile,
        first_episode=first_episode,
        action_delay=env.action_delay,
        sensing=env.sensing(),
        airframe=None if env.airframe == "point" else JSBSimAirframe(env.airframe),
        randomize=tuple(env.randomize),
    )
    transforms = []
    if safeguards is not None:
        transforms.append(SafeguardTransform(limits, control or ControlSpec(), safeguards))
    transforms.append(ActionScaling())
    if heading_only:
        transforms.append(HeadingOnlyAction())
    transforms += [
        FormationObservation(env.distance_scale, compile=env.compile),
        FormationReward(
            reward.distance_weight,
            reward.violation_penalty,
            env.distance_scale,
            reward.closing_weight,
            env.swarm_speed * env.dt,
        ),
    ]
    return TransformedEnv(base, Compose(*transforms))
