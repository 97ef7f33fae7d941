"""Past the validator: direction compliance on `turning` under roll dynamics at cone margins
narrower than the one the validator asks for.

    PYTHONPATH=. .venv/bin/python experiments/roll_margin_probe.py

``rlctl eval`` refuses a roll rate whose ``roll_lag`` on the scenario's tightest turn does
not fit in the cone margin (``rlctl.schema.env._check_roll``): on turning's 950 m turns
it asks 20 deg at 180 deg/s, 40 deg at 60 deg/s and 52 deg at 40 deg/s. This flies the
safeguarded laws (and the shipped heading-only policy, whose file carries its 10 deg
margin) at narrower margins anyway, spawns within the validator's drift limit, seed 0,
500 episodes each, to show what the refusal protects against and how much of the margin
the episodes use. Beside them fly two planted adversaries inside the same safeguards.
``EdgeSeeker``: it commands the cone's edge (90 deg - margin off the swarm, which the
direction rule lets through) on the side the swarm's turn pushes the drone over, at
v_max (where out-turning the swarm takes the steepest bank) unless the speed rule sets
the speed. Every turn reversal of the swarm makes it reverse across the whole cone and
arrive banked toward the edge the swarm is turning it past: it aims at the case
``roll_lag`` bounds, without the full wrong-way bank that bound allows for.
``Lookahead`` searches instead: each step it flies ten constant commands (five headings
across the cone, at v_min and v_max) four steps ahead on the true dynamics from the
drone's true heading, speed and bank, the swarm turning at its current rate, and
commands the one that carries the heading furthest from the swarm's.
Prints a markdown table.
"""

import copy
import math
from dataclasses import replace

import torch
from torch import nn

from rlctl.controllers.keyed import KeyedModule
from rlctl.controllers.safeguards import with_safeguards
from rlctl.envs.build import make_env
from rlctl.evaluate.flight import run_episodes
from rlctl.evaluate.runner import stable_seed
from rlctl.policies.registry import ControllerContext, make_controller
from rlctl.sim.physics import compliant_cone, integrate, normalize_command, wrap_angle
from tests.conftest import POLICY, eval_config

CFG = eval_config()
# (roll rate deg/s, the validator's margin, its spawn limit deg): `rlctl eval` run by hand
LEVELS = ((180.0, 20.0, 83.0), (60.0, 40.0, 76.0), (40.0, 52.0, 71.0))
MARGINS = (10.0, 15.0, 20.0, 30.0, 40.0, 52.0)
LAWS = ("proportional+safeguards", "intercept+safeguards", "random+safeguards")
ADVERSARY = "edge seeker + safeguards"
ADVERSARIES = (ADVERSARY, "lookahead + safeguards")


class EdgeSeeker(nn.Module):
    """The planted adversary (module docstring); straight swarm: the left edge."""

    def __init__(self, limits, control):
        super().__init__()
        self.limits, self.edge = limits, compliant_cone(math.radians(control.cone_margin))

    def forward(self, rel_heading, swarm_rate):
        # the swarm turning left (rate > 0) lowers the relative heading: the right edge
        side = torch.where(swarm_rate > 0, -1.0, 1.0)
        speed = torch.full_like(rel_heading, self.limits.v_max)
        return normalize_command(side * self.edge, speed, self.limits)


class Lookahead(nn.Module):
    """The searching adversary (module docstring)."""

    HORIZON = 4  # control steps

    def __init__(self, limits, control):
        super().__init__()
        self.limits = limits
        edge = compliant_cone(math.radians(control.cone_margin))
        headings = torch.tensor([-1.0, -0.5, 0.0, 0.5, 1.0]) * edge
        speeds = torch.tensor([limits.v_min, limits.v_max])
        self.headings = headings.repeat(2)  # [10] candidates
        self.speeds = speeds.repeat_interleave(5)

    def forward(self, drone_heading, speed, swarm_heading, swarm_rate, bank):
        n, c, lim = drone_heading.shape[0], self.headings.numel(), self.limits
        rep = lambda t: t.repeat_interleave(c)  # noqa: E731 - [N] -> [N * c], candidate-minor
        cmd_h, cmd_v = self.headings.repeat(n), self.speeds.repeat(n)
        h, v, b, sw = rep(drone_heading), rep(speed), rep(bank), rep(swarm_heading)
        rate, zero = rep(swarm_rate), torch.zeros(n * c)
        widest = zero
        for _ in range(self.HORIZON):
            _, _, h, v, _, b = integrate(zero, zero, h, v, sw, rate, cmd_h, cmd_v, lim, b)
            sw = sw + rate * lim.dt
            widest = torch.maximum(widest, wrap_angle(h - sw).abs())
        best = widest.view(n, c).argmax(-1)
        return normalize_command(self.headings[best], self.speeds[best], lim)


def controller(name, ctx, sc):
    """A registered controller, or a planted adversary inside the same safeguards."""
    if name not in ADVERSARIES:
        return make_controller(name, ctx, stable_seed(0, "turning", name), sc)
    if name == ADVERSARY:
        module = EdgeSeeker(ctx.limits, ctx.control)
        keys = ["rel_heading", "swarm_rate"]
    else:
        module = Lookahead(ctx.limits, ctx.control)
        keys = ["drone_heading", "speed", "swarm_heading", "swarm_rate", "bank"]
    policy = KeyedModule(module, in_keys=keys, out_keys=["action"])
    return with_safeguards(policy, ctx.limits, ctx.control, ctx.safeguards)


def main() -> None:
    print("| roll rate | margin | validator | controller | violating episodes | mean speed |")
    print("|---|---|---|---|---|---|")
    for roll, needed, spawn in LEVELS:
        env_spec = replace(CFG.env, roll_rate=roll)
        sc = copy.deepcopy(CFG.scenario["turning"])
        sc.rel_heading = [-spawn, spawn]
        for margin in (m for m in MARGINS if m <= needed):
            control = replace(CFG.control, cone_margin=margin)
            verdict = "accepts" if margin >= needed else "refuses"
            names = (*LAWS, *ADVERSARIES) + (("rl",) if margin == CFG.control.cone_margin else ())
            for name in names:
                ctx = ControllerContext(env_spec.limits(), control, CFG.safeguards, str(POLICY))
                # the episodes `rlctl eval` flies on turning at seed 0
                env = make_env(env_spec, sc, num_envs=500, seed=stable_seed(0, "turning"))
                m = run_episodes(env, controller(name, ctx, sc), zigzag_threshold=5.0).metrics
                broke = int((m["direction_violations"] > 0).sum())
                speed = float(m["approach_speed"].mean())
                print(
                    f"| {roll:g} | {margin:g} | {verdict} | {name} | {broke} | {speed:.1f} |",
                    flush=True,
                )


if __name__ == "__main__":
    main()
