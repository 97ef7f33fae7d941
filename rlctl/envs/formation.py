"""The batched TorchRL environment: N drones, each joining its own swarm's formation.

The base env speaks physics: its action is the command (heading relative to the swarm in
[-pi, pi], speed in [v_min, v_max]) and it reports the relative geometry in the swarm frame.
Observation preprocessing, the [-1, 1] action mapping, the reward and the safeguards are
transforms (``rlctl.envs.transforms``), composed by ``rlctl.envs.build.make_env``.
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Bounded, Composite, Unbounded
from torchrl.envs import EnvBase

from rlctl.sim.physics import (
    FlightLimits,
    advance_swarm,
    command_bounds,
    integrate,
    rotate,
    wrap_angle,
)
from rlctl.sim.scenario import ScenarioSpec, sample_initial_state
from rlctl.sim.swarm import SwarmPlan, concat_plans, sample_plan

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
        compile_step: bool = False,
    ):
        super().__init__(batch_size=torch.Size([num_envs]), device=device)
        self.limits = limits
        self.scenario = scenario
        self.max_steps = scenario.max_steps or max_steps
        self.rng = torch.Generator()
        self._make_specs()
        self._state: dict[str, torch.Tensor] = {}
        self._plan = None
        self._advance = torch.compile(advance, dynamic=True) if compile_step else advance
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
        sc = self.scenario
        tolerance = math.inf if sc.speed_tolerance is None else sc.speed_tolerance
        self._state, out = self._advance(
            self._state,
            self._plan.seg_end,
            self._plan.seg_rate,
            tensordict.get("action"),
            self.limits,
            (sc.end_distance, tolerance, sc.max_distance, self.max_steps),
        )
        return TensorDict(out, batch_size=self.batch_size)

    def _observe(self, violation, accel, turn_rate) -> TensorDict:
        rate = SwarmPlan(self._plan.seg_end, self._plan.seg_rate).turn_rate(self._state["time"])
        out = observe(self._state, rate, self.limits)
        out.update(violation=violation.unsqueeze(-1), accel=accel, turn_rate=turn_rate)
        return TensorDict(out, batch_size=self.batch_size)


def observe(s: dict, rate: torch.Tensor, lim: FlightLimits) -> dict:
    """Relative geometry in the swarm frame, plus the world-frame positions for recording."""
    set_pos = s["swarm_pos"] + rotate(s["offset"], s["swarm_heading"])
    rel_pos = rotate(s["drone_pos"] - set_pos, -s["swarm_heading"])
    off = s["offset"]
    # Set-point velocity in the swarm frame: V_s e_x + omega x offset.
    set_velocity = torch.stack((lim.swarm_speed - rate * off[:, 1], rate * off[:, 0]), -1)
    return {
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
        "step_count": s["step_count"],
    }


def advance(s: dict, seg_end, seg_rate, action, lim: FlightLimits, ends: tuple):
    """One control step of every episode: a pure function of tensors, so it compiles whole.

    ``ends`` = (end_distance, speed_tolerance or inf, max_distance, max_steps).
    """
    end_distance, tolerance, max_distance, max_steps = ends
    rate = SwarmPlan(seg_end, seg_rate).turn_rate(s["time"])
    x, y, heading, speed, violation = integrate(
        s["drone_pos"][:, 0],
        s["drone_pos"][:, 1],
        s["drone_heading"],
        s["speed"],
        s["swarm_heading"],
        rate,
        action[..., 0],
        action[..., 1],
        lim,
    )
    sw_pos, sw_heading = advance_swarm(
        s["swarm_pos"], s["swarm_heading"], rate, lim.swarm_speed, lim.dt
    )
    new = {
        "drone_pos": torch.stack((x, y), dim=-1),
        "drone_heading": wrap_angle(heading),
        "speed": speed,
        "offset": s["offset"],
        "swarm_pos": sw_pos,
        "swarm_heading": wrap_angle(sw_heading),
        "time": s["time"] + lim.dt,
        "step_count": s["step_count"] + 1,
    }
    out = observe(new, SwarmPlan(seg_end, seg_rate).turn_rate(new["time"]), lim)
    out["accel"] = (speed - s["speed"]) / lim.dt
    out["turn_rate"] = (heading - s["drone_heading"]) / lim.dt
    out["violation"] = violation.unsqueeze(-1)
    psi = out["rel_heading"]
    speed_error = torch.hypot(speed * torch.cos(psi) - lim.swarm_speed, speed * torch.sin(psi))
    distance = out["distance"]
    terminated = (distance < end_distance) & (speed_error < tolerance * lim.swarm_speed)
    truncated = (new["step_count"].squeeze(-1) >= max_steps) | (distance > max_distance)
    truncated = truncated & ~terminated
    out["terminated"] = terminated.unsqueeze(-1)
    out["truncated"] = truncated.unsqueeze(-1)
    out["done"] = (terminated | truncated).unsqueeze(-1)
    out["reward"] = torch.zeros_like(speed).unsqueeze(-1)
    return new, out
