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

from rlctl.sim.bounds import join_time_lower_bound
from rlctl.sim.physics import (
    FlightLimits,
    advance_swarm,
    command_bounds,
    integrate,
    wrap_angle,
)
from rlctl.sim.random import EpisodeStream
from rlctl.sim.randomize import LEVEL_KEYS, RANDOMIZABLE, delayed_command, episode_levels
from rlctl.sim.scenario import ScenarioSpec, sample_initial_state
from rlctl.sim.sensing import Sensing, next_fix, show_fix, take_fix
from rlctl.sim.swarm import SwarmPlan, concat_plans, sample_plan, turn_rate
from rlctl.sim.wind import ground_speed_error, has_wind, initial_wind, step_wind, wind_now

_VECTORS = ("rel_pos", "set_velocity", "drone_pos", "swarm_pos", "set_pos")
_SCALARS = (
    "rel_heading",
    "speed",
    "distance",
    "drone_heading",
    "swarm_heading",
    "swarm_rate",
    "time",
)
_DIAGNOSTICS = ("accel", "turn_rate")  # mean over the control step


class DroneFormationEnv(EnvBase):
    """Fixed-wing drones in the horizontal plane, integrated with ``limits.substeps`` sub-steps.

    Limits on speed, longitudinal and lateral acceleration hold at every sub-step; the
    direction constraint (cos of the true relative heading >= 0, or on the ground track in
    wind) is checked at every sub-step and a breach sets ``violation`` for the control step.
    ``rel_pos`` and ``rel_heading`` are what controllers see: the truth, or a sensed fix
    (``rlctl.sim.sensing``).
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
        first_episode: int = 0,
        action_delay: int = 0,
        sensing: Sensing | None = None,
        airframe=None,
        randomize: tuple[str, ...] = (),
    ):
        super().__init__(batch_size=torch.Size([num_envs]), device=device)
        self.limits = limits
        self.scenario = scenario
        self.max_steps = scenario.max_steps or max_steps
        if action_delay < 0:
            raise ValueError(f"action_delay={action_delay} is invalid: allowed >= 0 control steps")
        self.action_delay = action_delay
        self.sensing = None if sensing is None or sensing.perfect else sensing
        self.airframe = airframe  # None: the point model; or what flies it (rlctl.sim.airframe)
        if not set(randomize) <= set(RANDOMIZABLE):
            raise ValueError(f"randomize={randomize} is invalid: allowed names in {RANDOMIZABLE}")
        self.randomize = tuple(randomize)  # disturbances drawn per episode (rlctl.sim.randomize)
        self.rng = EpisodeStream(num_envs, first_episode, self.device)
        self._make_specs()
        self._state: dict[str, torch.Tensor] = {}
        self._plan = None
        self.compile_step = compile_step
        self._advance = torch.compile(advance) if compile_step else advance
        self.set_seed(seed)

    # --- specs ----------------------------------------------------------------------
    def _make_specs(self) -> None:
        n, dev = self.batch_size, self.device
        low, high = command_bounds(self.limits)
        self.action_spec = Bounded(
            low=torch.tensor(low, device=dev).expand(*n, 2),
            high=torch.tensor(high, device=dev).expand(*n, 2),
            shape=(*n, 2),
            device=dev,
        )
        obs = {k: Unbounded(shape=(*n, 2), device=dev) for k in _VECTORS}
        obs.update({k: Unbounded(shape=n, device=dev) for k in _SCALARS + _DIAGNOSTICS})
        flag = {"n": 1, "shape": (*n, 1), "dtype": torch.bool, "device": dev}
        obs["violation"] = Binary(**flag)
        if self.limits.roll_rate is not None:
            obs["bank"] = Unbounded(shape=n, device=dev)  # rad, + = turning left
        if has_wind(self.limits):
            obs["wind"] = Unbounded(shape=(*n, 2), device=dev)  # world frame, the next step's
        if self.sensing is not None:  # the truth beside the fix controllers see
            obs["true_rel_pos"] = Unbounded(shape=(*n, 2), device=dev)
            obs["true_rel_heading"] = Unbounded(shape=n, device=dev)
        obs["step_count"] = Unbounded(shape=(*n, 1), dtype=torch.int64, device=dev)
        obs["episode"] = Unbounded(shape=n, dtype=torch.int64, device=dev)
        self.observation_spec = Composite(obs, shape=n, device=dev)
        self.reward_spec = Unbounded(shape=(*n, 1), device=dev)
        self.done_spec = Composite(
            done=Binary(**flag),
            terminated=Binary(**flag),
            truncated=Binary(**flag),
            shape=n,
            device=dev,
        )

    def _set_seed(self, seed: int | None) -> None:
        self.rng.manual_seed(int(seed) if seed is not None else 0)

    # --- reset / step ---------------------------------------------------------------
    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        n = self.batch_size[0]
        mask = None
        if tensordict is not None and "_reset" in tensordict and self._state:
            mask = tensordict.get("_reset").reshape(n)  # a first reset draws every env
        episode, keys = self.rng.draw(mask)
        init = sample_initial_state(self.scenario, self.limits, keys)
        plan = sample_plan(self.scenario.swarm, keys, self.limits.swarm_speed)
        zeros = torch.zeros(n, device=self.device)
        # Structure of arrays: every entry is a contiguous [N] tensor, so the compiled step
        # runs one vectorized loop over the drones.
        fresh = {
            "x": init.drone_pos[:, 0].contiguous(),
            "y": init.drone_pos[:, 1].contiguous(),
            "heading": init.drone_heading,
            "speed": init.drone_speed,
            "off_x": init.offset[:, 0].contiguous(),
            "off_y": init.offset[:, 1].contiguous(),
            "swarm_x": zeros,
            "swarm_y": zeros,
            "swarm_heading": init.swarm_heading,
            "time": zeros,
            "step_count": torch.zeros(n, dtype=torch.int64, device=self.device),
            "episode": episode,
        }
        if self.limits.roll_rate is not None:
            fresh["bank"] = zeros  # wings level at the spawn
        fresh.update(episode_levels(keys, self.randomize, self.action_delay))
        if has_wind(self.limits):
            fresh.update(initial_wind(keys, self.limits, fresh))
        if self.sensing is not None:  # the first fix, at the spawn
            truth = observe(fresh, zeros, self.limits)
            rel = truth["rel_pos"]
            fix = take_fix(
                keys,
                fresh["step_count"],
                rel[:, 0],
                rel[:, 1],
                truth["rel_heading"],
                self.sensing,
                fresh,
            )
            fresh.update(sense_key=keys, **fix)
        if self.action_delay:  # until the first command lands: hold the spawn's flight
            held = (self.action_delay, n)
            spawn = wrap_angle(init.drone_heading - init.swarm_heading)
            fresh["queued_heading"] = spawn.expand(held).contiguous()
            fresh["queued_speed"] = init.drone_speed.expand(held).contiguous()
        if mask is None or not self._state:
            self._state, self._plan = fresh, plan
        else:
            self._state = {k: torch.where(mask, v, self._state[k]) for k, v in fresh.items()}
            self._plan = concat_plans(self._plan, plan, mask)
        out = self._observe(torch.zeros_like(zeros, dtype=torch.bool), zeros, zeros)
        for key in ("done", "terminated", "truncated"):
            out[key] = torch.zeros(n, 1, dtype=torch.bool, device=self.device)
        return out

    def ends(self) -> tuple:
        """``advance``'s end tests: (end_distance, speed_tolerance or inf, max_distance,
        max_steps)."""
        sc = self.scenario
        tolerance = math.inf if sc.speed_tolerance is None else sc.speed_tolerance
        return sc.end_distance, tolerance, sc.max_distance, self.max_steps

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        self._state, out = self._advance(
            self._state,
            self._plan.seg_end,
            self._plan.seg_rate,
            tensordict.get("action"),
            self.limits,
            self.ends(),
            self.sensing,
            **({} if self.airframe is None else {"fly": self.airframe.integrate}),
        )
        # fresh kernel outputs of the right shapes: skip the per-entry validation
        return TensorDict._new_unsafe(out, batch_size=self.batch_size, device=self.device)

    def runtime_state(self) -> dict:
        """The episodes in flight as plain CPU tensors: with the collector's carrier, what a
        checkpoint needs so that a resumed run steps on exactly where it stopped."""
        return {
            "state": {k: v.cpu().clone() for k, v in self._state.items()},
            "seg_end": self._plan.seg_end.cpu().clone(),
            "seg_rate": self._plan.seg_rate.cpu().clone(),
            "episode_stream": self.rng.get_state(),
        }

    def load_runtime_state(self, saved: dict) -> None:
        """Put back what ``runtime_state`` returned (same batch size and scenario)."""
        n = self.batch_size[0]
        shapes = {k: v.shape for k, v in saved["state"].items()}
        if (
            shapes != {k: v.shape for k, v in self._state.items()}
            or saved["seg_end"].shape[-1] != n
        ):
            raise ValueError(
                "runtime state of another env batch (or action_delay, roll_rate, wind, sensing, "
                "randomize)"
            )
        dev = self.device
        self._state = {k: v.to(dev).clone() for k, v in saved["state"].items()}
        self._plan = SwarmPlan(saved["seg_end"].to(dev).clone(), saved["seg_rate"].to(dev).clone())
        self.rng.set_state(saved["episode_stream"])

    @staticmethod
    def process_rng_state() -> torch.Tensor:
        """The torch RNG of the process this env is stepped in. In a collector worker that
        is the worker's exploration noise and random-phase actions, which its checkpoint
        must hold too; TorchRL reaches a worker's env, not its process."""
        return torch.get_rng_state()

    @staticmethod
    def load_process_rng_state(state: torch.Tensor) -> None:
        """Put back what ``process_rng_state`` returned."""
        torch.set_rng_state(state)

    def join_time_bound(self, envs: slice = slice(None)) -> torch.Tensor:
        """Per env of ``envs``, the certified lower bound on the time to join of the
        episodes just reset (s; ``rlctl.sim.bounds``): no compliant controller joins sooner."""
        plan = self._plan
        return join_time_lower_bound(
            {k: v[..., envs] for k, v in self._state.items()},  # queues are [k, N]
            plan.seg_end[:, envs],
            plan.seg_rate[:, envs],
            self.limits,
            self.scenario.end_distance,
            self.max_steps,
        )

    def turns_seen(self, steps: torch.Tensor) -> torch.Tensor:
        """Per env, the swarm turns begun within the first ``steps`` ``[N]`` control steps."""
        straight = self.limits.swarm_speed / self.scenario.swarm.curve_radius_min
        return self._plan.turns_begun(steps * self.limits.dt, straight * (1 + 1e-6))

    def _observe(self, violation, accel, turn_rate) -> TensorDict:
        out = observe(self._state, self._plan.turn_rate(self._state["time"]), self.limits)
        if self.sensing is not None:
            show_fix(self._state, out)
        out.update(violation=violation.unsqueeze(-1), accel=accel, turn_rate=turn_rate)
        return TensorDict(out, batch_size=self.batch_size, device=self.device)


def _pair(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """``[N, 2]`` view of a ``[2, N]`` buffer: compiled kernels store (and later read) whole
    contiguous rows, where an interleaved [N, 2] layout would keep them from vectorizing."""
    return torch.stack((a, b)).T


def observe(s: dict, rate: torch.Tensor, lim: FlightLimits) -> dict:
    """Relative geometry in the swarm frame, plus the world-frame positions for recording."""
    c, sn = torch.cos(s["swarm_heading"]), torch.sin(s["swarm_heading"])
    ox, oy = s["off_x"], s["off_y"]
    dx, dy = s["x"] - s["swarm_x"], s["y"] - s["swarm_y"]
    # drone - set position, rotated into the swarm frame: R(-h)(drone - swarm) - offset.
    rx, ry = c * dx + sn * dy - ox, c * dy - sn * dx - oy
    out = {
        "rel_pos": _pair(rx, ry),
        "rel_heading": wrap_angle(s["heading"] - s["swarm_heading"]),
        "speed": s["speed"],
        "distance": torch.hypot(rx, ry),
        # Set-point velocity in the swarm frame: V_s e_x + omega x offset.
        "set_velocity": _pair(lim.swarm_speed - rate * oy, rate * ox),
        "swarm_rate": rate,
        "drone_pos": _pair(s["x"], s["y"]),
        "drone_heading": s["heading"],
        "swarm_pos": _pair(s["swarm_x"], s["swarm_y"]),
        "swarm_heading": s["swarm_heading"],
        "set_pos": _pair(s["swarm_x"] + c * ox - sn * oy, s["swarm_y"] + sn * ox + c * oy),
        "time": s["time"],
        "step_count": s["step_count"].unsqueeze(-1),
        "episode": s["episode"],
    }
    if "bank" in s:
        out["bank"] = s["bank"]
    wind = wind_now(s)
    if wind is not None:
        out["wind"] = _pair(*wind)
    return out


def advance(s, seg_end, seg_rate, action, lim: FlightLimits, ends, sensing=None, fly=integrate):
    """One control step of every episode: a pure function of tensors, so it compiles whole.

    ``action`` is ``[N, 2]`` (heading relative to the swarm, speed); ``ends`` =
    (end_distance, speed_tolerance or inf, max_distance, max_steps); ``sensing``: the sensor
    model (``rlctl.sim.sensing``, None: exact); ``fly``: the flight model (``integrate``'s).
    """
    end_distance, tolerance, max_distance, max_steps = ends
    # Copy the command into contiguous rows first: a strided read of the [N, 2] action
    # would keep inductor from vectorizing the sub-step loop over the drones.
    command = torch.stack((action[:, 0], action[:, 1]))
    queue = {}
    if "queued_heading" in s:  # an actuation delay: fly the oldest command, queue this one
        command, queue = delayed_command(s, command)
    rate = turn_rate(seg_end, seg_rate, s["time"])
    wind = wind_now(s)
    x, y, heading, speed, violation, bank = fly(
        s["x"],
        s["y"],
        s["heading"],
        s["speed"],
        s["swarm_heading"],
        rate,
        command[0],
        command[1],
        lim,
        s.get("bank"),
        wind,
    )
    swarm_x, swarm_y, swarm_heading = advance_swarm(
        s["swarm_x"], s["swarm_y"], s["swarm_heading"], rate, lim.swarm_speed, lim.dt
    )
    new = {
        "x": x,
        "y": y,
        "heading": wrap_angle(heading),
        "speed": speed,
        "off_x": s["off_x"],
        "off_y": s["off_y"],
        "swarm_x": swarm_x,
        "swarm_y": swarm_y,
        "swarm_heading": wrap_angle(swarm_heading),
        "time": s["time"] + lim.dt,
        "step_count": s["step_count"] + 1,
        "episode": s["episode"],
    }
    if bank is not None:
        new["bank"] = bank
    if "wind_x" in s:
        new.update(step_wind(s, lim))
    new.update(queue)
    new.update({k: s[k] for k in LEVEL_KEYS if k in s})  # the episode's randomized levels
    out = observe(new, turn_rate(seg_end, seg_rate, new["time"]), lim)
    out["accel"] = (speed - s["speed"]) / lim.dt
    out["turn_rate"] = (heading - s["heading"]) / lim.dt
    out["violation"] = violation.unsqueeze(-1)
    speed_error = ground_speed_error(out["rel_heading"], speed, wind, new["swarm_heading"], lim)
    distance = out["distance"]
    terminated = (distance < end_distance) & (speed_error < tolerance * lim.swarm_speed)
    truncated = (new["step_count"] >= max_steps) | (distance > max_distance)
    truncated = truncated & ~terminated
    out["terminated"] = terminated.unsqueeze(-1)
    out["truncated"] = truncated.unsqueeze(-1)
    out["done"] = (terminated | truncated).unsqueeze(-1)
    out["reward"] = torch.zeros_like(speed).unsqueeze(-1)
    if sensing is not None:  # the truth decided the step; controllers see the fix
        rel = out["rel_pos"]
        new["sense_key"] = s["sense_key"]
        new.update(
            next_fix(s, new["step_count"], rel[:, 0], rel[:, 1], out["rel_heading"], sensing)
        )
        show_fix(new, out)
    return new, out


def flown_rel_heading(td) -> torch.Tensor:
    """The true heading relative to the swarm in an env output: ``rel_heading``, or under
    sensing (where that is the fix controllers see) the truth ``show_fix`` kept."""
    return td["true_rel_heading"] if "true_rel_heading" in td else td["rel_heading"]


def true_rel_pos(td) -> torch.Tensor:
    """The true ``rel_pos`` in an env output, as ``flown_rel_heading`` (for renders)."""
    return td["true_rel_pos"] if "true_rel_pos" in td else td["rel_pos"]
