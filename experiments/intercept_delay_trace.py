"""Where INTERCEPT (no safeguards) breaks the direction constraint under an actuation delay.

    PYTHONPATH=. .venv/bin/python experiments/intercept_delay_trace.py

``results/realism/delay.md`` counts its violating turning episodes (spawns within +-80 deg,
seed 0, 500 episodes) at k = 3 and 5. This flies the same episodes step by step and
prints, for each violating episode, the steps up to its first violation: the relative
heading before and after the step, the command computed at the step and the one flown
(computed k steps earlier), the speed and the swarm's turn rate.
"""

import copy
import math
from dataclasses import replace

import torch

from rlctl.envs.build import make_env
from rlctl.evaluate.runner import stable_seed
from rlctl.policies.registry import ControllerContext, make_controller
from rlctl.sim.physics import denormalize_action
from tests.conftest import eval_config

CFG = eval_config()
SHOWN = 6  # steps before the first violation


def trace(delay: int) -> None:
    env_spec = replace(CFG.env, action_delay=delay)
    sc = copy.deepcopy(CFG.scenario["turning"])
    sc.rel_heading = [-80.0, 80.0]
    ctx = ControllerContext(env_spec.limits(), CFG.control, CFG.safeguards)
    # the episodes and controller seed `rlctl eval` flies (seed 0)
    env = make_env(env_spec, sc, num_envs=500, seed=stable_seed(0, "turning"))
    policy = make_controller("intercept", ctx, stable_seed(0, "turning", "intercept"), sc)
    limits = env_spec.limits()
    td, steps = env.reset(), []
    ended = torch.zeros(500, dtype=torch.bool)
    for _ in range(env.base_env.max_steps):
        td = policy(td)
        command = denormalize_action(td["action"], limits)[0]
        row = {"rel": td["rel_heading"], "rate": td["swarm_rate"], "command": command}
        row["speed"] = td["speed"]
        td = env.step(td)["next"]
        row["after"], row["broke"] = td["rel_heading"], td["violation"][:, 0] & ~ended
        steps.append(row)
        ended |= td["done"][:, 0]
        if ended.all():
            break
    broke = torch.stack([s["broke"] for s in steps])
    episodes = broke.any(0).nonzero()[:, 0].tolist()
    print(f"## action_delay={delay}: {len(episodes)} violating episodes\n")
    deg = math.degrees
    for e in episodes:
        first = int(broke[:, e].nonzero()[0])
        print(f"episode {e}, first violating step {first}")
        for t in range(max(0, first - SHOWN), first + 1):
            s, flown = steps[t], steps[t - delay]["command"][e] if t >= delay else math.nan
            print(
                f"  t={t:3d} heading {deg(s['rel'][e]):7.2f} -> {deg(s['after'][e]):7.2f}"
                f"  computed {deg(s['command'][e]):7.2f}  flown {deg(flown):7.2f}"
                f"  speed {float(s['speed'][e]):5.1f}  swarm {deg(s['rate'][e]):5.2f} deg/s"
            )
    print()


if __name__ == "__main__":
    for k in (3, 5):
        trace(k)
