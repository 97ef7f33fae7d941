"""rlctl certify: the bounds are sound, a spike between grid points is never proven, the CLI."""

import json
import math
import subprocess

import pytest
import torch
from rerun.chunk import RrdReader

from rlctl.certify.bounds import SLACK, crown_bounds, interval_bounds
from rlctl.certify.boxes import (
    MIRROR,
    grid_cells,
    mirror_points,
    observation_bounds,
    observe,
    sample_points,
)
from rlctl.certify.job import certify, load_subject
from rlctl.certify.network import Mlp
from rlctl.certify.properties import make_property
from rlctl.certify.refine import PROVEN, REFUTED, decide
from rlctl.certify.subject import replayed_commands
from rlctl.policies.files import read_policy
from rlctl.policies.learned import rl_controller, train_config_from_yaml
from rlctl.policies.networks import make_actor
from rlctl.schema.certify import CertifyConfig, RefineSpec, Thresholds
from rlctl.schema.checks import ConfigError
from rlctl.schema.grid import GridSpec
from rlctl.train.checkpoint import save_policy
from tests.conftest import POLICY, RLCTL

FULL_ACTION = POLICY.parent / "sac_full_action.pt"
SMALL = GridSpec(x_max=3000, y_max=3000, dx=1500, dy=1500, dtheta=90)


def _random_net(activation: str, depth: int, gen) -> Mlp:
    sizes = [5] + [32] * depth + [4]
    weights = [
        torch.randn(o, i, generator=gen, dtype=torch.float64) / math.sqrt(i) * 1.5
        for i, o in zip(sizes, sizes[1:], strict=False)
    ]
    biases = [0.3 * torch.randn(o, generator=gen, dtype=torch.float64) for o in sizes[1:]]
    return Mlp(weights, biases, activation)


@pytest.mark.parametrize("activation", ["relu", "tanh", "elu"])
def test_crown_bounds_hold_on_sampled_and_attacked_points(activation):
    """>= 10^5 random points and a gradient attack per box never leave the bounds."""
    gen = torch.Generator().manual_seed(7)
    spec = torch.tensor([[1.0, 0, 0, 0], [0, 1.0, 0, 0], [1.0, -1.0, 0, 0]], dtype=torch.float64)
    for depth in (1, 2, 3):
        net = _random_net(activation, depth, gen)
        centre = 2 * torch.rand(100, 5, generator=gen, dtype=torch.float64) - 1
        radius = 0.3 * torch.rand(100, 5, generator=gen, dtype=torch.float64)
        lo, hi = centre - radius, centre + radius
        lower, upper = crown_bounds(net, lo, hi, spec)
        i_lo, i_hi = interval_bounds(net, lo, hi)
        assert ((upper - lower)[:, :2] <= (i_hi - i_lo)[:, :2] + 2 * SLACK + 1e-9).all()
        x = lo[:, None] + (hi - lo)[:, None] * torch.rand(
            100, 400, 5, generator=gen, dtype=torch.float64
        )
        out = net.forward(x) @ spec.T
        assert (out <= upper[:, None]).all() and (out >= lower[:, None]).all()
        for row in range(len(spec)):  # push each output row up, then down
            for sign in (1.0, -1.0):
                x = ((lo + hi) / 2).clone().requires_grad_(True)
                for _ in range(50):
                    y = net.forward(x) @ spec.T
                    (g,) = torch.autograd.grad(sign * y[:, row].sum(), x)
                    x = torch.minimum(torch.maximum(x + 0.05 * (hi - lo) * g.sign(), lo), hi)
                    x = x.detach().requires_grad_(True)
                y = (net.forward(x) @ spec.T).detach()
                assert (y <= upper).all() and (y >= lower).all()


def test_observation_bounds_enclose_the_observation():
    """Boxes anywhere (through the set position, across +-180 deg) enclose what the policy sees."""
    gen = torch.Generator().manual_seed(3)
    scale = torch.tensor([20000.0, 20000.0, math.pi], dtype=torch.float64)
    centre = (2 * torch.rand(4000, 3, generator=gen, dtype=torch.float64) - 1) * scale
    centre[:500, :2] *= 1e-3  # around the set position, inside the 1 m clamp
    width = torch.rand(4000, 3, generator=gen, dtype=torch.float64) * torch.tensor(
        [3000, 3000, 0.6]
    )
    lo, hi = centre - width, centre + width
    o_lo, o_hi = observation_bounds(lo, hi, 5000.0)
    points = sample_points(lo, hi, 50, gen)
    obs = observe(points, 5000.0)
    assert (obs >= o_lo[:, None]).all() and (obs <= o_hi[:, None]).all()
    assert torch.allclose(observe(mirror_points(points), 5000.0), MIRROR * obs)


@pytest.mark.parametrize("policy", [POLICY, FULL_ACTION])
def test_policy_command_bounds_hold_for_the_real_controller(policy):
    """On each shipped policy, the float32 controller's commands stay within the box bounds."""
    subject, actor, train_cfg, _ = load_subject(policy)
    controller = rl_controller(actor, train_cfg, subject.limits, safeguards=False)
    gen = torch.Generator().manual_seed(5)
    lo, hi = grid_cells(GridSpec(dtheta=15))
    pick = torch.randint(0, len(lo), (2000,), generator=gen)
    lo, hi = lo[pick], hi[pick]
    h_lo, h_hi, s_lo, s_hi = subject.command_bounds(lo, hi)
    points = sample_points(lo, hi, 50, gen)  # 10^5 points
    for heading, speed in (
        subject.commands(points),
        replayed_commands(subject, controller, points, safeguarded=False),
    ):
        assert (heading >= h_lo[:, None] - 1e-9).all() and (heading <= h_hi[:, None] + 1e-9).all()
        assert (speed >= s_lo[:, None] - 1e-6).all() and (speed <= s_hi[:, None] + 1e-6).all()


def _planted_policy(path, shell: float | None):
    """The shipped policy's config with planted weights: heading 0 everywhere, plus (when
    ``shell`` is given) a 179 deg spike on a 30 m wide ring at that distance."""
    payload = read_policy(POLICY)
    train_cfg = train_config_from_yaml(payload["config"])
    actor = make_actor(train_cfg)
    state = {k: torch.zeros_like(v) for k, v in actor.state_dict().items()}
    if shell is not None:
        q = shell / (shell + train_cfg.env.distance_scale)
        w = 15.0 * train_cfg.env.distance_scale / (shell + train_cfg.env.distance_scale) ** 2
        names = [k for k in state if k.endswith("weight")]
        w1, w2, w3 = names
        b1 = w1.replace("weight", "bias")
        for unit, offset in enumerate((q - w, q, q + w)):
            state[w1][unit, 2] = 1.0
            state[b1][unit] = -offset
        state[w2][0, :3] = torch.tensor([1.0, -2.0, 1.0])
        state[w3][0, 0] = 3.0 / w  # loc = 3 at the ring: heading pi * tanh(3) = 179 deg
    save_policy(path, actor_state=state, config_yaml=payload["config"], info={})
    return path


def _decide(path, name, grid=SMALL, **refine):
    subject, *_ = load_subject(path)
    lo, hi = grid_cells(grid)
    scale = torch.tensor([grid.dx, grid.dy, math.radians(grid.dtheta)], dtype=torch.float64)
    prop = make_property(name, subject, Thresholds())
    return decide(prop, lo, hi, RefineSpec(**refine), scale), lo, hi


def test_a_spike_between_grid_points_is_never_proven(tmp_path):
    """The ring at 2700 m misses every cell centre; cells it crosses are refuted, not proven."""
    path = _planted_policy(tmp_path / "spike.pt", shell=2700.0)
    verdicts, lo, hi = _decide(path, "direction", max_depth=10)
    subject, *_ = load_subject(path)
    centres = (lo + hi) / 2
    heading, _ = subject.commands(centres)
    assert heading.abs().max() < 0.01  # a grid-point check sees nothing
    corners = torch.stack(
        [torch.stack((a, b), -1) for a in (lo[:, 0], hi[:, 0]) for b in (lo[:, 1], hi[:, 1])]
    )
    d = corners.norm(dim=-1)
    crossed = (d.amin(0) < 2690) & (d.amax(0) > 2710)
    assert crossed.any()
    assert not (verdicts.status[crossed] == PROVEN).any()
    assert (verdicts.status[crossed] == REFUTED).any()
    far = (d.amin(0) > 2800) | (d.amax(0) < 2600)
    assert (verdicts.status[far] == PROVEN).all()  # and far from the ring it is proven
    cx = verdicts.counterexample[verdicts.status == REFUTED]
    assert ((cx[:, :2].norm(dim=-1) - 2700).abs() < 40).all()


def test_heading_zero_policy_proofs_and_a_replayed_progress_counterexample(tmp_path):
    """Heading 0 with the speed law: compliant, symmetric, continuous everywhere; abeam it
    does not close (cos(bearing) ~ 0), and the counterexample replays in the controller."""
    path = _planted_policy(tmp_path / "zero.pt", shell=None)
    for name in ("direction", "direction_safeguarded", "symmetry", "continuity"):
        verdicts, *_ = _decide(path, name, max_depth=2)
        applicable = verdicts.status != 3
        assert (verdicts.status[applicable] == PROVEN).all(), name
    cfg = CertifyConfig(
        policy=str(path),
        grid=GridSpec(dx=3000, dy=3000, dtheta=90),
        properties=["progress"],
        map_properties=["progress"],
    )
    report, *_ = certify(cfg)
    progress = report["properties"]["progress"]
    assert progress["counts"]["refuted"] > 0 and progress["counterexamples_replayed"] > 0
    assert progress["counterexamples_not_reproduced"] == 0
    for example in progress["worst_counterexamples"]:
        assert abs(example["x"]) < 3000 < abs(example["y"])  # abeam
        assert example["replayed_margin"] > 0


def test_safeguarded_direction_is_not_proven_with_the_direction_rule_off():
    """The safeguarded proof rests on the direction rule: with it off, a network heading
    beyond the cone reaches the command, and the certificate finds it."""
    from dataclasses import replace

    subject, *_ = load_subject(POLICY)
    subject.spec = replace(subject.spec, direction=False, convergence=False)
    grid = GridSpec(x_max=6000, y_max=6000, dx=1500, dy=1500, dtheta=30)
    lo, hi = grid_cells(grid)
    scale = torch.tensor([grid.dx, grid.dy, math.radians(grid.dtheta)], dtype=torch.float64)
    prop = make_property("direction_safeguarded", subject, Thresholds())
    verdicts = decide(prop, lo, hi, RefineSpec(max_depth=2), scale)
    assert (verdicts.status == REFUTED).any()
    raw = decide(
        make_property("direction", subject, Thresholds()), lo, hi, RefineSpec(max_depth=2), scale
    )
    assert torch.equal(verdicts.status == REFUTED, raw.status == REFUTED)


def test_certify_cli_writes_the_certificate_and_refuses_bad_keys(tmp_path):
    run_dir = tmp_path / "cert"
    args = [
        RLCTL,
        "certify",
        f"policy={POLICY}",
        "grid.x_max=6000",
        "grid.y_max=6000",
        "grid.dtheta=45",
        "refine.max_depth=3",
        "slices=[0]",
        f"hydra.run.dir={run_dir}",
    ]
    run = subprocess.run(args, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr[-2000:]
    report = json.loads((run_dir / "certificate.json").read_text())
    assert set(report["properties"]) == set(CertifyConfig().properties)
    safe = report["properties"]["direction_safeguarded"]
    assert safe["counts"]["proven"] == safe["cells"]  # the safeguards' guarantee, per cell
    for r in report["properties"].values():
        assert r["proven_but_flagged_at_centre"] in (0, None)
    assert (run_dir / "certificate_+0deg.png").stat().st_size > 10000
    assert (run_dir / "certificate.rrd").stat().st_size > 1000
    assert "| direction |" in (run_dir / "certificate.md").read_text()
    analyze = [RLCTL, "analyze", *args[2:6], f"certificate={run_dir / 'certificate.pt'}"]
    shown = subprocess.run(
        [*analyze, f"hydra.run.dir={tmp_path / 'an'}"], capture_output=True, text=True
    )
    assert shown.returncode == 0, shown.stderr[-2000:]
    recorded = RrdReader(tmp_path / "an" / "analysis.rrd").store().schema().entity_paths()
    assert {f"/analysis/certificate/{name}" for name in report["properties"]} <= {
        str(p) for p in recorded
    }
    other = subprocess.run(
        [*analyze, "grid.dtheta=90", f"hydra.run.dir={tmp_path / 'an2'}"],
        capture_output=True,
        text=True,
    )
    assert other.returncode != 0 and "allowed a certificate of the same grid" in other.stderr
    bad = subprocess.run(
        [*args[:3], "properties=[direction,bogus]", f"hydra.run.dir={tmp_path / 'bad'}"],
        capture_output=True,
        text=True,
    )
    assert bad.returncode != 0
    assert "properties='bogus' is invalid" in bad.stderr and "Traceback" not in bad.stderr
    assert not (tmp_path / "bad").exists()


def test_certify_validation_names_key_value_and_range():
    with pytest.raises(ConfigError, match="refine.max_depth=-1"):
        from rlctl.schema.certify import validate_certify

        validate_certify(CertifyConfig(policy="x", refine=RefineSpec(max_depth=-1)))


def test_trust_map_hands_uncertified_cells_to_proportional(tmp_path):
    """The certified supervisor flies the grid only where the certificate proved the map's
    properties; a trust map of another policy is refused."""
    from rlctl.analysis.discrete import discretize, grid_states
    from rlctl.certify.job import run_certify
    from rlctl.policies.files import ArtifactError, write_payload
    from rlctl.policies.registry import ControllerContext, make_controller
    from rlctl.schema.supervisor import SupervisorSpec

    grid = GridSpec(x_max=6000, y_max=6000, dx=1500, dy=1500, dtheta=45)
    cfg = CertifyConfig(policy=str(POLICY), grid=grid, slices=[0.0], map_properties=["direction"])
    cfg.refine.max_depth = 3
    run_certify(cfg, tmp_path / "cert")
    grid_file = tmp_path / "grid.pt"
    write_payload(grid_file, discretize(POLICY, grid))
    _, _, train_cfg, _ = load_subject(POLICY)
    trust = tmp_path / "cert" / "trust_map.pt"
    ctx = ControllerContext(
        train_cfg.env.limits(),
        train_cfg.control,
        train_cfg.safeguards,
        grid=str(grid_file),
        supervisor=SupervisorSpec(trust_map=str(trust)),
    )
    supervised = make_controller("supervised", ctx)
    states = grid_states(grid, train_cfg.env.swarm_speed).reshape(-1)
    out = supervised(states.clone())
    trusted = torch.load(trust, weights_only=True)["trusted"].reshape(-1)
    assert 0 < int(trusted.sum()) < trusted.numel()
    assert torch.equal(out["grid_clamped"], ~trusted)  # every grid cell is on the map
    actions = out["action"][~trusted]
    prop = make_controller("proportional+safeguards", ctx)(states.clone())["action"][~trusted]
    assert torch.allclose(actions, prop)  # handed off: PROPORTIONAL, then the safeguards
    coarse_grid = tmp_path / "coarse_grid.pt"
    write_payload(coarse_grid, discretize(POLICY, GridSpec(x_max=6000, y_max=6000, dtheta=90)))
    ctx.grid = str(coarse_grid)
    with pytest.raises(ArtifactError, match="grid.s own cells"):
        make_controller("supervised", ctx)
    other = _planted_policy(tmp_path / "zero.pt", shell=None)
    zero_grid = tmp_path / "zero_grid.pt"
    write_payload(zero_grid, discretize(other, grid))
    ctx.grid = str(zero_grid)
    with pytest.raises(ArtifactError, match="trust_map"):
        make_controller("supervised", ctx)


def test_reachable_horizon_holds_for_simulated_flights():
    """From random states in each cell, the real dynamics under the network never violate
    the direction constraint within the horizon the reachability proved."""
    from rlctl.certify.reach import reach_horizon
    from rlctl.sim.physics import integrate

    subject, actor, train_cfg, _ = load_subject(POLICY)
    grid = GridSpec(x_max=6000, y_max=6000, dx=1500, dy=1500, dtheta=15)
    lo, hi = grid_cells(grid)
    scale = torch.tensor([grid.dx, grid.dy, math.radians(grid.dtheta)], dtype=torch.float64)
    steps = 12
    horizon, dynamics, _ = reach_horizon(subject, lo, hi, steps, 1, scale)
    assert (horizon >= dynamics).all() and (horizon > dynamics).any()
    lim = subject.limits
    controller = rl_controller(actor, train_cfg, lim, safeguards=False)
    gen = torch.Generator().manual_seed(11)
    start = sample_points(lo, hi, 40, gen).reshape(-1, 3).float()
    cell = torch.arange(len(lo)).repeat_interleave(40)
    x, y, heading = start[:, 0].clone(), start[:, 1].clone(), start[:, 2].clone()
    speed = lim.v_min + (lim.v_max - lim.v_min) * torch.rand(len(x), generator=gen)
    zero = torch.zeros_like(x)
    for t in range(steps):  # the float32 controller and simulator, as an eval flies them
        rel = torch.stack((x - lim.swarm_speed * t * lim.dt, y, heading), -1).double()
        cmd_h, cmd_s = replayed_commands(subject, controller, rel, safeguarded=False)
        x, y, heading, speed, bad, _ = integrate(
            x, y, heading, speed, zero, zero, cmd_h.float(), cmd_s.float(), lim
        )
        assert not (bad & (t < horizon[cell])).any(), t


@pytest.mark.parametrize("policy", [POLICY, FULL_ACTION])
def test_degenerate_boxes_hold_the_float32_controller_at_saturation(policy):
    """A box of one point: the controller's float32 command (tanh saturated in many cells)
    lies in its bounds, so the action slack covers float32 rounding near +-1."""
    subject, actor, train_cfg, _ = load_subject(policy)
    controller = rl_controller(actor, train_cfg, subject.limits, safeguards=False)
    lo, hi = grid_cells(GridSpec(dtheta=15))
    centres = (lo + hi) / 2
    h_lo, h_hi, s_lo, s_hi = subject.command_bounds(centres, centres)
    heading, speed = replayed_commands(subject, controller, centres, safeguarded=False)
    assert ((heading >= h_lo) & (heading <= h_hi)).all()
    assert ((speed >= s_lo) & (speed <= s_hi)).all()


def test_speed_rule_off_flies_the_padded_mid_speed_in_bounds_and_points():
    from dataclasses import replace

    subject, *_ = load_subject(POLICY)
    subject.spec = replace(subject.spec, speed=False)
    lo, hi = grid_cells(SMALL)
    mid = 0.5 * (subject.limits.v_min + subject.limits.v_max)
    _, _, s_lo, s_hi = subject.command_bounds(lo, hi)
    _, speed = subject.commands(sample_points(lo, hi, 5, torch.Generator().manual_seed(0)))
    assert (s_lo == mid).all() and (s_hi == mid).all() and (speed == mid).all()


def test_continuity_margin_wraps_headings():
    subject, *_ = load_subject(POLICY)
    prop = make_property("continuity", subject, Thresholds())
    points = torch.zeros(1, 1, 3, dtype=torch.float64)
    centres = torch.ones(1, 3, dtype=torch.float64)

    def commands(p, path):  # 179 deg at the point, -179 deg at the centre
        at_centre = bool((p == 1).all())
        heading = torch.full(p.shape[:-1], math.radians(-179.0 if at_centre else 179.0))
        return heading.double(), torch.full(p.shape[:-1], 140.0).double()

    margin = prop.margin(commands, points, centres)
    assert margin.item() == pytest.approx(2.0 - Thresholds().continuity_heading_deg)
