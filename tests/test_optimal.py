"""The sampling MPC: compliant (tight turns included), at least PROPORTIONAL, within the
bounds, and joining by the scenario's own test (distance and speed tolerance)."""

import math

import pytest
import torch

from rlctl.evaluate.report import summarize
from rlctl.evaluate.runner import evaluate
from rlctl.sim.physics import closing_speed_bound

from .conftest import eval_config


@pytest.mark.slow  # a sampling MPC over every step of 32 episodes: minutes on 2 cores
def test_optimal_respects_and_approaches_the_analytic_bounds():
    cfg = eval_config(
        "controllers=[optimal,proportional]",
        "scenarios=[catch_up,spawn_ahead,turning,train]",
        "episodes=16",
        "batch_size=16",
        "record.episodes=0",
    )
    s = summarize(evaluate(cfg)[0])
    lim = cfg.env.limits()
    widest = math.atan2(3000.0, 10000.0)  # both spawn boxes: |lateral| <= 3 km, >= 10 km away
    ahead_bound = float(closing_speed_bound(torch.tensor(widest), lim))
    behind_bound = float(closing_speed_bound(torch.tensor(math.pi - widest), lim))
    for scenario, bound, tight in (
        ("catch_up", ahead_bound, lim.v_max - lim.swarm_speed),
        ("spawn_ahead", behind_bound, lim.swarm_speed),
    ):
        opt, prop = s[scenario]["optimal"], s[scenario]["proportional"]
        assert opt["compliant"] and opt["success_rate"] == 1.0
        # PROPORTIONAL's own rollout is a candidate: the tuned gain is matched, within 1 %
        assert opt["mean_approach_speed"] >= 0.99 * prop["mean_approach_speed"]
        assert opt["mean_approach_speed"] <= bound
        assert opt["mean_approach_speed"] >= 0.85 * tight  # close to the bound where it is tight
    turning = s["turning"]["optimal"]  # turns at the tightest radius the validator accepts
    assert turning["compliant"] and turning["success_rate"] == 1.0
    assert turning["mean_approach_speed"] > s["turning"]["proportional"]["mean_approach_speed"]
    # train also asks for the swarm's velocity within 5 %: a plan that only reached the
    # distance used to count as joined, and the MPC joined 14 % of train episodes
    train = s["train"]["optimal"]
    assert train["compliant"] and train["success_rate"] == 1.0
