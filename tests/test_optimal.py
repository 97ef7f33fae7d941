"""The sampling MPC: compliant (tight turns included), at least PROPORTIONAL, within the
bounds, and joining by the scenario's own test (distance and speed tolerance)."""

import math
from dataclasses import replace

import pytest
import torch

from rlctl.controllers.baselines import step_keys
from rlctl.controllers.optimal import Optimal
from rlctl.evaluate.report import summarize
from rlctl.evaluate.runner import evaluate
from rlctl.schema.control import ControlSpec, OptimalSpec
from rlctl.sim.physics import FlightLimits, closing_speed_bound, normalize_command
from rlctl.sim.scenario import ScenarioSpec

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


def test_planning_only_the_flying_episodes_changes_no_bit_of_theirs():
    """A finished row is not planned; every flying row's command, step after step (the best
    plan seeds the next step), is bit for bit what it is when every row is planned."""
    lim, n, gen = FlightLimits(), 61, torch.Generator().manual_seed(3)
    spec = OptimalSpec(candidates=12, horizon=6)  # 12: rows that do not fill a vector
    tight = ScenarioSpec(end_distance=5.0)  # rows near it planned exactly, the rest coarsely
    every, flying_only = (Optimal(lim, ControlSpec(), tight, spec) for _ in range(2))
    rel_pos = torch.randn(n, 2, generator=gen) * 4000
    rel_heading = torch.rand(n, generator=gen) - 0.5
    speed = 70 + 130 * torch.rand(n, generator=gen)
    along, across = 140 + 20 * torch.rand(n, generator=gen), 20 * torch.rand(n, generator=gen)
    set_velocity = torch.stack((along, across), -1)
    set_velocity = set_velocity.t().contiguous().t()  # column-major, as the env's
    rate, episode = 0.02 * torch.randn(n, generator=gen), torch.arange(n)
    none_done, done = torch.zeros(n, 1, dtype=torch.bool), torch.zeros(n, 1, dtype=torch.bool)
    for step in range(5):
        inputs = (rel_pos, rel_heading, speed, set_velocity, rate, episode)
        count = torch.full((n, 1), step)
        want, got = every(*inputs, count, none_done), flying_only(*inputs, count, done)
        flying = ~done.squeeze(1)
        assert torch.equal(got[flying], want[flying])
        along = normalize_command(torch.zeros(1), torch.tensor([lim.swarm_speed]), lim)
        assert torch.equal(got[~flying], along.expand(int((~flying).sum()), 2))
        done |= torch.rand(n, 1, generator=gen) < 0.2
        rel_pos, rel_heading = 0.9 * rel_pos, 0.8 * rel_heading
    assert 0 < int(done.sum()) < n
    # The rollouts themselves (a command hides a rounding that flips no choice): the end
    # distances of every plan, to the bit.
    rows, plans = (~done.squeeze(1)).nonzero().squeeze(1), torch.rand(n, 12, 6, generator=gen)
    state = (rel_pos, rel_heading, speed, rate)
    every_row = torch.arange(n)
    _, want = every._rollouts(*state, set_velocity, every_row, plans - 0.5, 100 + plans, lim)
    flown = [t[rows] for t in state]
    _, got = every._rollouts(*flown, set_velocity, rows, plans[rows] - 0.5, 100 + plans[rows], lim)
    assert torch.equal(got, want[rows])


def test_a_far_episode_cannot_join_within_the_horizon_and_only_it_is_planned_coarsely():
    """The episodes planned with the coarse model are those no plan can join within the
    horizon, even by the exact dynamics; every other episode gets, bit for bit, the command
    of an MPC that plans all of them exactly."""
    lim, n, gen = FlightLimits(), 200, torch.Generator().manual_seed(5)
    scenario, spec = ScenarioSpec(end_distance=5.0), OptimalSpec(candidates=12, horizon=6)
    exact = Optimal(lim, ControlSpec(), scenario, replace(spec, coarse_substeps=lim.substeps))
    coarse = Optimal(lim, ControlSpec(), scenario, spec)
    rel_pos = torch.randn(n, 2, generator=gen) * 2500
    rel_heading = torch.rand(n, generator=gen) - 0.5
    speed = 70 + 130 * torch.rand(n, generator=gen)
    set_velocity = torch.stack((140 + 20 * torch.rand(n, generator=gen), torch.zeros(n)), -1)
    rate, episode = torch.zeros(n), torch.arange(n)
    count = torch.zeros(n, 1, dtype=torch.long)
    state = (rel_pos, rel_heading, speed, set_velocity, rate, episode, count)
    want = exact(*state, torch.zeros(n, 1, dtype=torch.bool))
    got = coarse(*state, torch.zeros(n, 1, dtype=torch.bool))
    reach = scenario.end_distance + spec.horizon * lim.dt * (lim.v_max + set_velocity[:, 0])
    near = rel_pos.norm(dim=-1) <= reach
    assert 10 < int(near.sum()) < n - 10
    assert torch.equal(got[near], want[near])
    assert not torch.equal(got[~near], want[~near])  # the coarse model is in use
    # Fly every far episode's candidate plans exactly: none joins within the horizon.
    far = (~near).nonzero().squeeze(1)
    headings, speeds = exact._plans(step_keys(0, episode[far], count[far]))
    flown = [t[far] for t in (rel_pos, rel_heading, speed, rate)]
    cost, _ = exact._rollouts(*flown, set_velocity, far, headings, speeds, lim)
    assert cost.isinf().all()
