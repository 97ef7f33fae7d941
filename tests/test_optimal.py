"""The sampling MPC: compliant (tight turns included), at least PROPORTIONAL, within the
bounds, and joining by the scenario's own test (distance and speed tolerance)."""

import math

import pytest
import torch

from rlctl.controllers.optimal import Optimal, join_steps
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


@pytest.mark.parametrize("end_distance", [5.0, 1500.0])  # the exact and the coarse model
def test_planning_only_the_flying_episodes_changes_no_bit_of_theirs(end_distance):
    """A finished row is not planned; every flying row's command, step after step (the best
    plan seeds the next step), is bit for bit what it is when every row is planned."""
    lim, n, gen = FlightLimits(), 61, torch.Generator().manual_seed(3)
    spec = OptimalSpec(candidates=12, horizon=6)  # 12: rows that do not fill a vector
    scenario = ScenarioSpec(end_distance=end_distance)
    every, flying_only = (Optimal(lim, ControlSpec(), scenario, spec) for _ in range(2))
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
    _, want = every._rollouts(*state, set_velocity, torch.arange(n), plans - 0.5, 100 + plans)
    flown = [t[rows] for t in state]
    _, got = every._rollouts(*flown, set_velocity, rows, plans[rows] - 0.5, 100 + plans[rows])
    assert torch.equal(got, want[rows])


def test_only_a_join_distance_of_a_step_of_travel_or_more_is_planned_coarsely():
    """A join distance under v_max * dt (200 m; close_up's 5 m) is planned with the env's
    own sub-steps whatever ``coarse_substeps`` says; 200 m and more with ``coarse_substeps``
    (at most the env's): the end distances of the same plans tell which model flew them."""
    lim, n, gen = FlightLimits(), 40, torch.Generator().manual_seed(5)
    state = (torch.randn(n, 2, generator=gen) * 1000, torch.rand(n, generator=gen) - 0.5)
    state += (70 + 130 * torch.rand(n, generator=gen), 0.02 * torch.randn(n, generator=gen))
    set_velocity = torch.stack((140 + 20 * torch.rand(n, generator=gen), torch.zeros(n)), -1)
    plans = torch.rand(n, 12, 8, generator=gen)

    def end_gaps(end_distance, substeps):
        spec = OptimalSpec(candidates=12, horizon=8, coarse_substeps=substeps)
        mpc = Optimal(lim, ControlSpec(), ScenarioSpec(end_distance=end_distance), spec)
        return mpc._rollouts(*state, set_velocity, torch.arange(n), plans - 0.5, 100 + plans)[1]

    step = lim.v_max * lim.dt
    for tight in (5.0, step - 1):
        assert torch.equal(end_gaps(tight, 1), end_gaps(tight, lim.substeps))
    for loose in (step, 1500.0):
        assert not torch.equal(end_gaps(loose, 1), end_gaps(loose, lim.substeps))
    assert torch.equal(end_gaps(1500.0, lim.substeps), end_gaps(1500.0, 99))


def test_a_join_counts_only_before_the_plan_first_breaks_the_constraint():
    """Plans (columns) over 4 steps (rows): a join, then a break; a break in the join step;
    a break, then a join; never a join; a join with no break; a second join after a first."""
    joins = torch.tensor(
        [[0, 0, 0, 0, 0, 0], [1, 1, 0, 0, 0, 1], [0, 0, 1, 0, 1, 0], [0, 0, 0, 0, 0, 1]]
    ).bool()
    breaks = torch.tensor(
        [[0, 0, 0, 0, 0, 0], [0, 1, 1, 1, 0, 0], [1, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0]]
    ).bool()
    want = torch.tensor([2, math.inf, math.inf, math.inf, 3, 2])
    assert torch.equal(join_steps(joins, breaks), want)


@pytest.mark.parametrize("h", [1, 254, 255, 256, 300])
def test_join_steps_counts_any_horizon_exactly(h):
    """Step counters change width at 255 steps: the first join and break must be those of
    a plain int64 count at every horizon, the last step included (no wrap-around)."""
    g = torch.Generator().manual_seed(h)
    joins, breaks = (torch.rand(h, 40, generator=g) < p for p in (2 / h, 1 / h))
    joins[:, :2], breaks[:, 0] = False, False
    joins[-1, 0] = True  # plan 0 joins in the last step, plan 1 never
    step = torch.arange(1, h + 1).reshape(h, 1)
    first_join, first_break = (torch.where(a, step, h + 1).amin(0) for a in (joins, breaks))
    want = torch.where(first_join < first_break, first_join.float(), math.inf)
    got = join_steps(joins, breaks)
    assert torch.equal(got, want) and got[0] == h and got[1] == math.inf
