"""The batched TorchRL environment: N drones, each joining its own swarm's formation.

The base env speaks physics: its action is the command (heading relative to the swarm in
[-pi, pi], speed in [v_min, v_max]) and it reports the relative geometry in the swarm frame.
Observation preprocessing, the [-1, 1] action mapping, the reward and the safeguards are
transforms (``rlctl.envs.transforms``), composed by ``rlctl.envs.build.make_env``.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Bounded, Composite, Unbounded
from torchrl.envs import EnvBase

from rlctl.sim.physics import (
    FlightLimits,
    advance_swarm,
    command_bounds,
    heading_vector,
    integrate,
    rotate,
    wrap_angle,
)
from rlctl.sim.scenario import ScenarioSpec, sample_initial_state
from rlctl.sim.swarm import concat_plans, sample_plan

_VECTORS = ("rel_pos", "set_velocity", "drone_pos", "swarm_pos", "set_pos")
_SCALARS = ("rel_heading", "speed", "distance", "drone_heading", "swarm_heading", "time")
_DIAGNOSTICS = ("accel", "turn_rate")  # mean over the control step


class DroneFormationEnv(EnvBase):
    """Fixed-wing drones in the horizontal plane, integrated with ``limits.substeps`` sub-steps.

    Limits on speed, longitudinal and lateral acceleration hold at every sub-step; the
    direction constraint cos(rel_heading) >= 0 is checked at every sub-step and a breach
    sets ``violation`` for the control step.
    """

    batch_locked = True

    def __init__(
        self,
        limits: FlightLimits,
        scenario: ScenarioSpec,
        num_envs: int,
        max_steps: int,
        seed: int = 0,
        device: str = "cpu",
        compile: bool = False,
    ):
        super().__init__(batch_size=torch.Size([num_envs]), device=device)
        self.limits = limits
        self.scenario = scenario
        self.max_steps = scenario.max_steps or max_steps
        self.rng = torch.Generator()
        self._make_specs()
        self._state: dict[str, torch.Tensor] = {}
        self._plan = None
        self._integrate = torch.compile(integrate, dynamic=True) if compile else integrate
        self.set_seed(seed)

    # --- specs ----------------------------------------------------------------------
    def _make_specs(self) -> None:
        n = self.batch_size
        low, high = command_bounds(self.limits)
        self.action_spec = Bounded(
            low=torch.tensor(low).expand(*n, 2),
            high=torch.tensor(high).expand(*n, 2),
            shape=(*n, 2),
        )
        obs = {k: Unbounded(shape=(*n, 2)) for k in _VECTORS}
        obs.update({k: Unbounded(shape=n) for k in _SCALARS + _DIAGNOSTICS})
        obs["violation"] = Binary(n=1, shape=(*n, 1), dtype=torch.bool)
        obs["step_count"] = Unbounded(shape=(*n, 1), dtype=torch.int64)
        self.observation_spec = Composite(obs, shape=n)
        self.reward_spec = Unbounded(shape=(*n, 1))
        self.done_spec = Composite(
            done=Binary(n=1, shape=(*n, 1), dtype=torch.bool),
            terminated=Binary(n=1, shape=(*n, 1), dtype=torch.bool),
            truncated=Binary(n=1, shape=(*n, 1), dtype=torch.bool),
            shape=n,
        )

    def _set_seed(self, seed: int | None) -> None:
        self.rng.manual_seed(int(seed) if seed is not None else 0)

    # --- reset / step ---------------------------------------------------------------
    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        n = self.batch_size[0]
        mask = None
        if tensordict is not None and "_reset" in tensordict:
            mask = tensordict.get("_reset").reshape(n)
        init = sample_initial_state(self.scenario, self.limits, n, self.rng)
        plan = sample_plan(self.scenario.swarm, n, self.limits.swarm_speed, self.rng)
        fresh = {
            "drone_pos": init.drone_pos,
            "drone_heading": init.drone_heading,
            "speed": init.drone_speed,
            "offset": init.offset,
            "swarm_pos": torch.zeros(n, 2),
            "swarm_heading": init.swarm_heading,
            "time": torch.zeros(n),
            "step_count": torch.zeros(n, 1, dtype=torch.int64),
        }
        if mask is None or not self._state:
            self._state, self._plan = fresh, plan
        else:
            for key, value in fresh.items():
                m = mask.reshape(n, *([1] * (value.dim() - 1)))
                self._state[key] = torch.where(m, value, self._state[key])
            self._plan = concat_plans(self._plan, plan, mask)
        zeros = torch.zeros(n, dtype=torch.bool)
        out = self._observe(zeros, torch.zeros(n), torch.zeros(n))
        out.update(
            {k: torch.zeros(n, 1, dtype=torch.bool) for k in ("done", "terminated", "truncated")}
        )
        return out

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        lim, s = self.limits, self._state
        action = tensordict.get("action")
        old_heading, old_speed = s["drone_heading"], s["speed"]
        rate = self._plan.turn_rate(s["time"])
        x, y, heading, speed, violation = self._integrate(
            s["drone_pos"][:, 0],
            s["drone_pos"][:, 1],
            old_heading,
            old_speed,
            s["swarm_heading"],
            rate,
            action[..., 0],
            action[..., 1],
            lim,
        )
        pos = torch.stack((x, y), dim=-1)
        sw_pos, sw_heading = advance_swarm(
            s["swarm_pos"], s["swarm_heading"], rate, lim.swarm_speed, lim.dt
        )
        time = s["time"] + lim.dt
        accel = (speed - old_speed) / lim.dt
        turn_rate = (heading - old_heading) / lim.dt
        s.update(drone_pos=pos, drone_heading=wrap_angle(heading), speed=speed)
        s.update(swarm_pos=sw_pos, swarm_heading=wrap_angle(sw_heading), time=time)
        s["step_count"] = s["step_count"] + 1
        out = self._observe(violation, accel, turn_rate)
        sc = self.scenario
        rel_vel = rotate(
            heading_vector(s["drone_heading"]) * speed.unsqueeze(-1), -s["swarm_heading"]
        )
        speed_err = (
            rel_vel
            - torch.stack((torch.full_like(speed, lim.swarm_speed), torch.zeros_like(speed)), -1)
        ).norm(dim=-1)
        terminated = out["distance"] < sc.end_distance
        if sc.speed_tolerance is not None:
            terminated &= speed_err < sc.speed_tolerance * lim.swarm_speed
        truncated = (s["step_count"].squeeze(-1) >= self.max_steps) | (
            out["distance"] > sc.max_distance
        )
        truncated &= ~terminated
        out["terminated"] = terminated.unsqueeze(-1)
        out["truncated"] = truncated.unsqueeze(-1)
        out["done"] = (terminated | truncated).unsqueeze(-1)
        out["reward"] = torch.zeros(self.batch_size[0], 1)
        return out

    # --- geometry ---------------------------------------------------------------------
    def _observe(self, violation, accel, turn_rate) -> TensorDict:
        s, lim = self._state, self.limits
        set_pos = s["swarm_pos"] + rotate(s["offset"], s["swarm_heading"])
        rel_pos = rotate(s["drone_pos"] - set_pos, -s["swarm_heading"])
        rate = self._plan.turn_rate(s["time"])
        # Set-point velocity in the swarm frame: V_s e_x + omega x offset.
        off = s["offset"]
        set_velocity = torch.stack((lim.swarm_speed - rate * off[:, 1], rate * off[:, 0]), -1)
        return TensorDict(
            {
                "rel_pos": rel_pos,
                "rel_heading": wrap_angle(s["drone_heading"] - s["swarm_heading"]),
                "speed": s["speed"],
                "distance": rel_pos.norm(dim=-1),
                "set_velocity": set_velocity,
                "drone_pos": s["drone_pos"],
                "drone_heading": s["drone_heading"],
                "swarm_pos": s["swarm_pos"],
                "swarm_heading": s["swarm_heading"],
                "set_pos": set_pos,
                "time": s["time"],
                "accel": accel,
                "turn_rate": turn_rate,
                "violation": violation.unsqueeze(-1),
                "step_count": s["step_count"].clone(),
            },
            batch_size=self.batch_size,
        )
