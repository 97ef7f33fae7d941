"""One step of the composed env (its transforms and the physics) as one pure function.

The Gymnasium face steps a batch of one. Once the physics is compiled, TorchRL's per-step
bookkeeping there (tensordict copies, spec checks, the transforms' dispatch) costs more
than the physics: 0.45 ms against 0.13 ms (experiments/results/benchmark_env.md).
``FusedStep`` calls the very functions the transforms of ``rlctl.envs.build.make_env``
call, in their order: the heading-only padding, ``ActionScaling``'s map, the safeguards,
the physics step (``advance``), the observation and the reward. So eager, it is the
transformed env's step bit for bit (tested); with ``env.compile=true`` it compiles whole,
one graph per step, the same to float rounding (tested). Eager, the physics' own ops
dominate: 633 steps/s against 542 for TorchRL's step of one drone, in the same run.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict
from torchrl.envs import ActionScaling, TransformedEnv

from rlctl.controllers.learned import pad_heading_only
from rlctl.controllers.safeguards import SAFEGUARD_FLAGS, apply_safeguards
from rlctl.envs.formation import advance
from rlctl.envs.transforms import (
    FormationObservation,
    FormationReward,
    HeadingOnlyAction,
    SafeguardTransform,
)

CARRIED = ("rel_pos", "rel_heading", "set_velocity", "distance")
"""What the next step reads of this one's output: the safeguards' inputs, the reward's
previous distance."""
REPORTED = ("violation", "terminated", "truncated", "true_rel_pos", "true_rel_heading")
"""What else a step hands back (the last two under sensing only): the episode ends, the
constraint, and the truth beside a sensed fix for renders."""


class FusedStep:
    """``fused(carried, action) -> out``: one step of a ``make_env`` env's episodes.

    ``carried`` holds the previous output's ``CARRIED`` keys (a reset's or a step's),
    ``action`` the policy's [-1, 1] action. ``out`` holds ``CARRIED`` and ``REPORTED``,
    ``observation``, ``reward`` and, with the safeguards on the action path, their
    ``SAFEGUARD_FLAGS``. The base env's state steps on as with ``env.step``; resets stay
    ``env.reset``'s.
    """

    def __init__(self, env: TransformedEnv):
        order = (
            SafeguardTransform,
            ActionScaling,
            HeadingOnlyAction,
            FormationObservation,
            FormationReward,
        )
        kinds = [type(t) for t in env.transform]
        needed = {ActionScaling, FormationObservation, FormationReward}
        if kinds != [k for k in order if k in kinds] or not needed <= set(kinds):
            raise ValueError(f"FusedStep: transforms {kinds} are not make_env's, in its order")
        found = dict(zip(kinds, env.transform, strict=True))
        self.env, self.base = env, env.base_env
        self.safeguards = found.get(SafeguardTransform)
        scaling = found[ActionScaling]
        if not scaling.standard_normal:
            raise ValueError("FusedStep: ActionScaling(standard_normal=False) is not make_env's")
        scaling.denormalize(torch.zeros(env.base_env.action_spec.shape))  # sets loc, scale
        self.loc, self.scale = scaling.loc, scaling.scale
        self.heading_only = HeadingOnlyAction in found
        self.observation, self.reward = found[FormationObservation], found[FormationReward]
        airframe = self.base.airframe
        self._fly = {} if airframe is None else {"fly": airframe.integrate}
        # dynamic=False: a batch size is fixed per env, and a graph per size stays static
        compiled = self.base.compile_step
        self._fused = torch.compile(self._step, dynamic=False) if compiled else self._step

    def start(self, reset) -> dict:
        """After ``env.reset()``: its output's ``CARRIED`` and ``REPORTED`` keys, observation
        and flags, and the base env's fresh state, each laid out as a step lays out its own
        (a [1] slice of a [1, 2] spawn keeps stride 2; a step writes stride 1), so the
        compiled step sees one layout and does not compile again after every reset."""
        dense = torch.contiguous_format
        base = self.base
        base._state = {k: v.clone(memory_format=dense) for k, v in base._state.items()}
        return _kept(reset)

    def restart(self, out: dict, done: torch.Tensor) -> dict:
        """After a step: the episodes that ended (``done`` ``[N]``) start their next one
        (TorchRL's partial reset, ``_reset`` = done) and the others fly on. Returns the
        step's ``out`` with the fresh episodes' start in their rows (the keys ``start``
        keeps), as TorchRL's ``step_and_maybe_reset`` merges them."""
        if not bool(done.any()):
            return out
        batch = self.base.batch_size
        # the partial reset's torch.where already writes every state tensor dense
        fresh = _kept(self.env.reset(TensorDict({"_reset": done.view(*batch, 1)}, batch)))
        rows = {k: done.view(-1, *[1] * (v.dim() - 1)) for k, v in fresh.items()}
        return {k: torch.where(rows[k], fresh[k], out[k]) for k in fresh}

    def __call__(self, carried: dict, action: torch.Tensor) -> dict:
        self.base._state, out = self._fused(self.base._state, carried, action)
        return out

    def _step(self, state: dict, carried: dict, action: torch.Tensor):
        base = self.base
        if self.heading_only:
            action = pad_heading_only(action)
        action = action * self.scale + self.loc  # ActionScaling's inverse map, as written there
        flags = {}
        if self.safeguards is not None:
            sg = self.safeguards
            heading, speed, acted = apply_safeguards(
                carried["rel_pos"],
                carried["rel_heading"],
                carried["set_velocity"],
                action[..., 0],
                action[..., 1],
                sg.limits,
                sg.control,
                sg.spec,
            )
            flags = dict(zip(SAFEGUARD_FLAGS, acted, strict=True))
            action = torch.stack((heading, speed), dim=-1)
        plan = base._plan
        state, out = advance(
            state,
            plan.seg_end,
            plan.seg_rate,
            action,
            base.limits,
            base.ends(),
            base.sensing,
            **self._fly,
        )
        result = {k: out[k] for k in (*CARRIED, *REPORTED) if k in out}
        result["observation"] = self.observation.compute(out["rel_pos"], out["rel_heading"])
        result["reward"] = self.reward.compute(
            carried["distance"], out["distance"], out["violation"]
        )
        result.update(flags)
        return state, result


def _kept(output) -> dict:
    """What a step hands on, of a reset's output: ``CARRIED``, ``REPORTED``, the observation
    and the safeguards' flags."""
    kept = (*CARRIED, *REPORTED, "observation", *SAFEGUARD_FLAGS)
    return {k: output[k] for k in kept if k in output}
