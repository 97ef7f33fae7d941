"""TorchRL transforms that turn the physical env into the RL problem of the paper.

- ``FormationObservation``: the paper's 5-value observation in [-1, 1];
- ``FormationReward``: distance reward plus a large penalty on direction violations;
- ``HeadingOnlyAction``: a [-1, 1]^1 heading action (speed left to the speed safeguard);
- ``SafeguardTransform``: the safeguards of ``rlctl.controllers.safeguards`` on the action
  path, with their activation flags reported in the next observation.

The [-1, 1] <-> physical action mapping is TorchRL's own ``ActionScaling``.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import Bounded, Composite, Unbounded
from torchrl.envs.transforms import Transform

from rlctl.controllers.learned import pad_heading_only
from rlctl.controllers.safeguards import SAFEGUARD_FLAGS, apply_safeguards
from rlctl.schema.control import ControlSpec, SafeguardSpec
from rlctl.sim.observation import OBSERVATION_SIZE, formation_observation, squash_distance
from rlctl.sim.physics import FlightLimits


class FormationObservation(Transform):
    """The paper's observation; ``compile`` fuses its dozen element-wise ops into one kernel."""

    def __init__(
        self, distance_scale: float = 5000.0, out_key: str = "observation", compile: bool = False
    ):
        super().__init__(in_keys=["rel_pos", "rel_heading"], out_keys=[out_key])
        self.distance_scale = distance_scale
        self._observe = torch.compile(formation_observation) if compile else formation_observation

    def compute(self, rel_pos: torch.Tensor, rel_heading: torch.Tensor) -> torch.Tensor:
        """The observation of ``rel_pos`` ``[..., 2]`` and ``rel_heading`` ``[...]``."""
        return self._observe(rel_pos, rel_heading, self.distance_scale)

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        obs = self.compute(next_tensordict.get("rel_pos"), next_tensordict.get("rel_heading"))
        return next_tensordict.set(self.out_keys[0], obs)

    def _reset(self, tensordict, tensordict_reset):
        return self._call(tensordict_reset)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        """Declare ``out_key``: the observation in [-1, 1], ``OBSERVATION_SIZE`` values."""
        shape = (*observation_spec.shape, OBSERVATION_SIZE)
        dev = observation_spec.device
        observation_spec[self.out_keys[0]] = Bounded(low=-1.0, high=1.0, shape=shape, device=dev)
        return observation_spec


class FormationReward(Transform):
    """r = -w_d squash(d) + w_c (d_prev - d) / (V_s dt) - w_v [d_swarm . d_drone < 0].

    The distance term is negative at every step, so the sooner the drone joins (which ends
    the episode) the higher the return, and the closer it is the less it loses per step. The
    closing term pays the distance closed during the step, in units of V_s dt: it makes the
    effect of one heading decision visible within the step (a weave at the cone's edge
    closes faster than flying straight), where the distance term alone only shows it after
    many steps.
    """

    def __init__(
        self,
        distance_weight: float = 1.0,
        violation_penalty: float = 10.0,
        distance_scale: float = 5000.0,
        closing_weight: float = 0.0,
        closing_scale: float = 140.0,
    ):
        super().__init__(in_keys=["distance", "violation"], out_keys=["reward"])
        self.distance_weight = distance_weight
        self.violation_penalty = violation_penalty
        self.distance_scale = distance_scale
        self.closing_weight = closing_weight
        self.closing_scale = closing_scale

    def compute(
        self, prev_distance: torch.Tensor, distance: torch.Tensor, violation: torch.Tensor
    ) -> torch.Tensor:
        """The reward ``[..., 1]`` of a step from ``prev_distance`` to ``distance`` ``[...]``,
        ``violation`` ``[..., 1]`` its direction breach."""
        d = distance.unsqueeze(-1)
        reward = squash_distance(d, self.distance_scale).mul_(-self.distance_weight)
        if self.closing_weight:
            closed = prev_distance.unsqueeze(-1) - d
            reward.add_(closed, alpha=self.closing_weight / self.closing_scale)
        return reward.add_(violation, alpha=-self.violation_penalty)

    def _step(self, tensordict, next_tensordict):
        reward = self.compute(
            tensordict.get("distance"),
            next_tensordict.get("distance"),
            next_tensordict.get("violation"),
        )
        return next_tensordict.set("reward", reward)

    def _call(self, next_tensordict):
        return next_tensordict


class HeadingOnlyAction(Transform):
    """Expose a [-1, 1]^1 heading action; speed is padded at mid-range for the speed safeguard."""

    def __init__(self):
        super().__init__(in_keys_inv=["action"], out_keys_inv=["action"])

    def _inv_apply_transform(self, action: torch.Tensor) -> torch.Tensor:
        return pad_heading_only(action)

    def transform_action_spec(self, action_spec: Composite) -> Composite:
        """The action the policy sees: [-1, 1]^1, the heading only."""
        leaf = action_spec["action"]
        shape = (*leaf.shape[:-1], 1)
        action_spec["action"] = Bounded(
            low=-1.0, high=1.0, shape=shape, dtype=leaf.dtype, device=leaf.device
        )
        return action_spec


class SafeguardTransform(Transform):
    """Apply the safeguards to the physical action; report which rules acted.

    Place it next to the base env (before ``ActionScaling`` in the list) so it sees the
    physical command. The flags of step t appear in the observation of step t + 1. The
    transform holds no state: the flags ride in the inverse-transformed tensordict, which
    TorchRL hands to ``_step`` together with the base env's output.
    """

    def __init__(self, limits: FlightLimits, control: ControlSpec, spec: SafeguardSpec):
        super().__init__(in_keys_inv=["action"], out_keys_inv=["action"])
        self.limits, self.control, self.spec = limits, control, spec

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action")
        heading, speed, flags = apply_safeguards(
            tensordict.get("rel_pos"),
            tensordict.get("rel_heading"),
            tensordict.get("set_velocity"),
            action[..., 0],
            action[..., 1],
            self.limits,
            self.control,
            self.spec,
        )
        for key, flag in zip(SAFEGUARD_FLAGS, flags, strict=True):
            tensordict.set(key, flag)
        return tensordict.set("action", torch.stack((heading, speed), dim=-1))

    def _step(self, tensordict, next_tensordict):
        for key in SAFEGUARD_FLAGS:
            next_tensordict.set(key, tensordict.get(key))
        return next_tensordict

    def _reset(self, tensordict, tensordict_reset):
        no = torch.zeros(
            tensordict_reset.batch_size, dtype=torch.bool, device=tensordict_reset.device
        )
        for key in SAFEGUARD_FLAGS:
            tensordict_reset.set(key, no)
        return tensordict_reset

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        """Declare the ``SAFEGUARD_FLAGS``: one bool per env and step."""
        for key in SAFEGUARD_FLAGS:
            observation_spec[key] = Unbounded(
                shape=observation_spec.shape, dtype=torch.bool, device=observation_spec.device
            )
        return observation_spec
