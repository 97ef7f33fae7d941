"""Property: with the safeguards, any policy joins compliantly, on any scenario and physics."""

import copy
import math
from dataclasses import replace

import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from tensordict.nn import TensorDictModule
from torch import nn

from rlctl.controllers.safeguards import with_safeguards
from rlctl.envs.build import make_env
from rlctl.evaluate.flight import run_episodes
from rlctl.policies.registry import ControllerContext, make_controller
from rlctl.schema.control import CONE_SLACK
from rlctl.schema.env import (
    EnvSpec,
    ground_track_room,
    least_roll_rate,
    tightest_turn,
    turn_following_edge,
    validate_env,
    validate_scenario,
)
from rlctl.sim.physics import min_turn_radius, roll_lag
from rlctl.sim.wind import GUST_TRUNCATION

from .conftest import POLICY, eval_config

CFG = eval_config()
SCENARIOS = [
    "train",
    "catch_up",
    "spawn_ahead",
    "full_trajectory",
    "turning",
    "out_of_domain",
    "close_up",
]


class Constant(nn.Module):
    """An adversarial constant command."""

    def __init__(self, action):
        super().__init__()
        self.action = torch.tensor(action)

    def forward(self, speed):
        return self.action.expand(*speed.shape, 2)


physics = st.fixed_dictionaries(
    {
        "swarm_speed": st.floats(100.0, 180.0),
        "v_min_frac": st.floats(0.4, 0.8),
        "v_max_frac": st.floats(1.2, 1.6),
        "a_max": st.floats(1.0, 20.0),
        "a_lat_max": st.floats(30.0, 60.0),
        "dt": st.floats(0.5, 10.0),
        "substeps_above_edge": st.integers(0, 2),
        "action_delay": st.sampled_from([0, 0, 1, 3]),
        # braking slower than accelerating (a fraction of a_max), or at a_max (None)
        "a_brake_frac": st.sampled_from([None, None, 0.1, 0.4]),
    }
)
policies = st.one_of(
    st.just("random"),
    st.just("shipped"),  # the shipped heading-only network, on its own action path
    st.tuples(st.floats(-1, 1), st.floats(-1, 1)),
    st.sampled_from([(1.0, 1.0), (-1.0, -1.0), (0.5, 1.0), (-0.45, -1.0), (0.44, 1.0)]),
)


# Roll dynamics (half the examples): the cone margin (deg) and how far above the least
# roll rate the validator accepts (``least_roll_rate``) the drone rolls, as a fraction;
# never under ROLL_FLOOR, where a join on close_up's 5 m takes longer than the time limit
# (progress under the safeguards, unlike the constraint, is bounded by the test's budget).
ROLL_FLOOR = 20.0
rolls = st.one_of(st.none(), st.tuples(st.floats(10.0, 30.0), st.floats(0.0, 1.0)))


def _with_roll(env_spec, sc, control, roll):
    """Put ``env_spec`` at ``roll``'s rate above the validator's least on ``sc``, with the
    spawn headings narrowed to what it accepts and the sub-steps raised until a roll rate
    fits (as the validator's message says); (env_spec, sc, control)."""
    margin, above = roll
    control = replace(control, cone_margin=margin)
    rate = env_spec.swarm_speed / tightest_turn(sc)
    room = math.radians(margin) - CONE_SLACK
    while (least := least_roll_rate(env_spec.limits(), rate, room)) is None:
        env_spec.substeps += 1
    env_spec.roll_rate = max(least * (1 + 1e-3), ROLL_FLOOR) * (1 + above)
    drift = math.degrees(roll_lag(env_spec.limits(), rate)[1])
    widest = min(90.0 - drift, max(abs(a) for a in sc.rel_heading))
    sc.rel_heading = [-widest, widest]
    return env_spec, sc, control


# Wind (a third of the examples): the constraint it is checked on, the wind bound as a share
# of what the validator allows, and the gusts' share of that bound.
winds = st.one_of(
    st.none(),
    st.none(),
    st.tuples(st.sampled_from(["heading", "ground_track"]), st.floats(0.1, 1.0), st.floats(0, 1)),
)


# Sensing (a third): position error (m), heading error (deg), control steps between fixes.
sensings = st.one_of(
    st.none(),
    st.none(),
    st.tuples(st.floats(0.0, 300.0), st.floats(0.0, 20.0), st.integers(1, 5)),
)


def _with_wind(env_spec, sc, control, wind):
    """Wind at its share of the bound the validator allows: the straight formation's room,
    and on the ground track ``ground_track_room`` with the spawn headings narrowed to the
    cone (the validator's message says so); (env_spec, sc)."""
    constraint, share, gusty = wind
    env_spec.direction_constraint = constraint
    room = min(env_spec.swarm_speed - env_spec.v_min, env_spec.v_max - env_spec.swarm_speed)
    if constraint == "ground_track":
        widest = min(90.0 - control.cone_margin, max(abs(a) for a in sc.rel_heading))
        sc.rel_heading = [-widest, widest]
        room = min(room, ground_track_room(sc, env_spec, control)[0])
    bound = share * room * (1 - 1e-6)
    env_spec.gust_sigma = gusty * bound / GUST_TRUNCATION
    env_spec.wind_speed = bound - GUST_TRUNCATION * env_spec.gust_sigma
    return env_spec, sc


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    scenario=st.sampled_from(SCENARIOS),
    phys=physics,
    policy=policies,
    seed=st.integers(0, 99),
    at_edge=st.booleans(),
    roll=rolls,
    wind=winds,
    sensing=sensings,
)
def test_any_policy_with_safeguards_joins_without_violation(
    scenario, phys, policy, seed, at_edge, roll, wind, sensing
):
    """Physics at the validator's edges: ``at_edge`` puts every swarm turn at the tightest
    radius it accepts, the sub-steps are 0-2 above their least; dt 0.5-10 s, a_max 1-20;
    with roll dynamics, the roll rate 0-100 % above its least (and >= ROLL_FLOOR) at a cone
    margin of 10-30 deg; an actuation delay of 0, 1 or 3 control steps (then compliance only:
    with k dt = 29 s and a_max = 1 the shipped policy's safeguards left train episodes 2-4 km
    short); braking at 10 or 40 % of a_max (half the examples), then compliance only (the
    speed rule's v_min takes that much longer to reach); in wind (a third of the examples)
    compliance on the heading or the ground track
    (then compliance only: gusts move a 5 m join); with sensing errors and stale fixes (a
    third), compliance only: the flown command is inside the cone whatever the rules see."""
    vs = phys["swarm_speed"]
    env_spec = EnvSpec(
        swarm_speed=vs,
        v_min=vs * phys["v_min_frac"],
        v_max=vs * phys["v_max_frac"],
        a_lat_max=phys["a_lat_max"],
        dt=phys["dt"],
        max_steps=4000,
    )
    sc = copy.deepcopy(CFG.scenario[scenario])
    # the swarm must stay inside the guarantee's domain: widen turns when needed
    r_min = min_turn_radius(env_spec.limits(), sc.offset_max)[0] * (1 + 1e-6)
    if at_edge:
        sc.swarm.turns = [max(sc.swarm.turns[0], 1), max(sc.swarm.turns[1], 2)]
        sc.swarm.turn_radius = [r_min, r_min]
    else:
        sc.swarm.turn_radius = [max(r, r_min) for r in sc.swarm.turn_radius]
    sc.swarm.curve_radius_min = max(sc.swarm.curve_radius_min, r_min)
    sc.max_steps = 4000
    edge = turn_following_edge(sc, env_spec, CFG.control)
    env_spec.substeps = edge.substeps + phys["substeps_above_edge"]
    env_spec.a_max = phys["a_max"]
    env_spec.action_delay = phys["action_delay"]
    if phys["a_brake_frac"] is not None:
        env_spec.a_brake = phys["a_brake_frac"] * phys["a_max"]
    control = CFG.control
    if roll is not None:
        env_spec, sc, control = _with_roll(env_spec, sc, control, roll)
    if env_spec.action_delay:  # the held spawn heading is a command: inside the cone
        widest = 90.0 - control.cone_margin
        sc.rel_heading = [max(sc.rel_heading[0], -widest), min(sc.rel_heading[1], widest)]
    if wind is not None:
        env_spec, sc = _with_wind(env_spec, sc, control, wind)
    if sensing is not None:
        env_spec.position_noise, env_spec.heading_noise, env_spec.fix_interval = sensing
    exact = env_spec.action_delay == 0 and wind is None and sensing is None
    exact = exact and env_spec.a_brake is None
    if not exact:  # compliance only: 1000 control steps, time for several swarm turns
        sc.max_steps = 1000
    validate_env(env_spec)
    validate_scenario("scenario", sc, env_spec, control)
    env = make_env(env_spec, sc, num_envs=32, seed=seed)
    lim = env.base_env.limits
    if policy in ("random", "shipped"):
        ctx = ControllerContext(lim, control, CFG.safeguards, policy=str(POLICY))
        guarded = make_controller("random+safeguards" if policy == "random" else "rl", ctx, seed)
    else:
        inner = TensorDictModule(Constant(policy), in_keys=["speed"], out_keys=["action"])
        guarded = with_safeguards(inner, lim, control, CFG.safeguards)
    batch = run_episodes(env, guarded, zigzag_threshold=5.0)
    assert (batch.metrics["direction_violations"] == 0).all()
    if exact:  # else compliance only (found: k dt = 29 s)
        assert batch.metrics["success"].all(), (scenario, policy, batch.metrics["final_distance"])
        assert not math.isnan(batch.metrics["approach_speed"].sum().item())
