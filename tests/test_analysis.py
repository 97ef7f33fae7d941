"""Local analysis: the consistency checks find planted flaws and pass a clean policy."""

import math

import pytest
import torch
from tensordict.nn import TensorDictModule

from rlctl.analysis.consistency import (
    ChecksSpec,
    analyze_controller,
    run_checks,
    sustained_share,
)
from rlctl.controllers.baselines import (
    CONTROLLER_KEYS,
    PAPER_GAIN,
    ControlSpec,
    Proportional,
    proportional_command,
)
from rlctl.controllers.intercept import intercept_velocity
from rlctl.controllers.safeguards import with_safeguards
from rlctl.policies.registry import ControllerContext, make_controller
from rlctl.schema.checks import ConfigError
from rlctl.schema.control import SafeguardSpec
from rlctl.schema.grid import GridSpec
from rlctl.sim.physics import FlightLimits, closing_speed, normalize_command

LIMITS = FlightLimits()
CONTROL = ControlSpec(gain=PAPER_GAIN)
"""A smooth PROPORTIONAL for the detectors to be tested against: at the tuned gain (0.3) the
law swings across a 3 km cell near the set point, which the discontinuity check flags."""
SPEC = GridSpec(x_max=30000, y_max=30000, dx=3000, dy=3000, dtheta=15)


class Flawed(torch.nn.Module):
    """PROPORTIONAL with one planted flaw, chosen by ``kind``."""

    def __init__(self, kind: str):
        super().__init__()
        self.kind = kind

    def forward(self, rel_pos, rel_heading, speed, set_velocity):
        heading, cmd_speed = proportional_command(rel_pos, set_velocity, LIMITS, CONTROL)
        x, y = rel_pos[..., 0], rel_pos[..., 1]
        if self.kind == "asymmetric":  # a bias to the left
            heading = (heading + math.radians(20)).clamp(-1.2, 1.2)
        elif self.kind == "discontinuous":  # a band where the heading flips side
            band = (x > 8000) & (x < 16000)
            heading = torch.where(band, -heading.sign() * 1.3, heading)
        elif self.kind == "straight_far_out":  # the paper's flaw beyond y = 20 km
            far = y.abs() > 20000
            heading = torch.where(far, torch.zeros_like(heading), heading)
            cmd_speed = torch.where(far, torch.full_like(cmd_speed, LIMITS.swarm_speed), cmd_speed)
        elif self.kind == "wrong_way":  # turns back when far ahead
            heading = torch.where(x > 20000, torch.full_like(heading, 2.5), heading)
        return normalize_command(heading, cmd_speed, LIMITS)


def flagged(module) -> dict[str, int]:
    policy = TensorDictModule(module, in_keys=CONTROLLER_KEYS, out_keys=["action"])
    analysis = analyze_controller(policy, SPEC, LIMITS)
    report = run_checks(analysis, ChecksSpec())
    return {name: r["flagged"] for name, r in report.items()}, analysis


def test_clean_analytic_policy_is_not_flagged():
    counts, _ = flagged(Proportional(LIMITS, CONTROL))
    assert counts == {"symmetry": 0, "discontinuity": 0, "goal_progress": 0, "direction": 0}


def test_asymmetric_policy_is_flagged_for_symmetry():
    counts, _ = flagged(Flawed("asymmetric"))
    assert counts["symmetry"] > 0.5 * SPEC.shape[0] * SPEC.shape[1] * SPEC.shape[2]
    assert counts["direction"] == 0 and counts["discontinuity"] == 0


def test_discontinuous_policy_is_flagged_at_the_band_edges():
    counts, analysis = flagged(Flawed("discontinuous"))
    assert counts["discontinuity"] > 0
    rel_pos, _ = SPEC.cells()
    x = rel_pos[..., 0][analysis.flags["discontinuity"]]
    assert ((x >= 6000) & (x <= 18000)).all()  # only around the band


def test_straight_far_out_is_flagged_for_goal_progress_beyond_20km():
    counts, analysis = flagged(Flawed("straight_far_out"))
    assert counts["goal_progress"] > 0
    rel_pos, _ = SPEC.cells()
    y = rel_pos[..., 1][analysis.flags["goal_progress"]]
    assert (y.abs() > 20000).all()


def test_wrong_way_is_flagged_and_the_safeguards_clear_it():
    counts, _ = flagged(Flawed("wrong_way"))
    assert counts["direction"] > 0
    policy = TensorDictModule(Flawed("wrong_way"), in_keys=CONTROLLER_KEYS, out_keys=["action"])
    guarded = with_safeguards(policy, LIMITS, CONTROL, SafeguardSpec())
    analysis = analyze_controller(guarded, SPEC, LIMITS)
    report = run_checks(analysis, ChecksSpec())
    assert report["direction"]["flagged"] == 0
    # and the analysis says who flew those cells: the direction rule, not the policy
    raw = analyze_controller(policy, SPEC, LIMITS)
    run_checks(raw, ChecksSpec())
    assert raw.overrides == {}  # no safeguards, nothing to mark
    assert (analysis.overrides["direction"] | ~raw.flags["direction"]).all()


def test_safeguard_overrides_are_drawn_on_the_slice_chart(tmp_path, monkeypatch):
    # the chart layer: this test only
    from rlctl.analysis.charts import slice_figure
    from rlctl.output.figures import plt

    policy = TensorDictModule(Flawed("wrong_way"), in_keys=CONTROLLER_KEYS, out_keys=["action"])
    guarded = with_safeguards(policy, LIMITS, CONTROL, SafeguardSpec())
    analysis = analyze_controller(guarded, SPEC, LIMITS)
    k = SPEC.slice_index(0.0)
    drawn = []
    real_scatter = plt.Axes.scatter

    def spy(axis, *args, **kwargs):
        drawn.append(kwargs.get("label") or "")
        return real_scatter(axis, *args, **kwargs)

    monkeypatch.setattr(plt.Axes, "scatter", spy)
    slice_figure(tmp_path / "s.png", analysis, k, "planted")
    cells = int(
        (analysis.overrides["direction"] | analysis.overrides["convergence"])[:, :, k].sum()
    )
    assert cells > 0
    assert f"safeguard flew PROPORTIONAL's heading ({cells} cells)" in drawn
    assert (tmp_path / "s.png").stat().st_size > 0


def test_pursuit_breaks_the_direction_constraint_behind():
    pursuit = make_controller("pursuit", ControllerContext(LIMITS, CONTROL, SafeguardSpec()))
    report = run_checks(analyze_controller(pursuit, SPEC, LIMITS), ChecksSpec())
    assert report["direction"]["flagged"] > 0


def test_best_closing_matches_the_analytic_bounds():
    analysis = analyze_controller(Proportional_policy(), SPEC, LIMITS)
    x, y, _ = SPEC.axes()
    best = analysis.best_closing
    ix0, iy0 = len(x) // 2, len(y) // 2
    behind = best[0, iy0]  # drone behind the set point: set point straight ahead
    ahead = best[-1, iy0]
    abeam = best[ix0, 0]
    assert behind == pytest.approx(LIMITS.v_max - LIMITS.swarm_speed, rel=1e-3)
    assert ahead == pytest.approx(LIMITS.swarm_speed, rel=1e-3)
    assert abeam == pytest.approx(LIMITS.v_max, rel=1e-3)  # instantaneous, falling behind
    assert abeam > math.sqrt(LIMITS.v_max**2 - LIMITS.swarm_speed**2)  # > sustained


def Proportional_policy():  # noqa: N802
    return TensorDictModule(
        Proportional(LIMITS, CONTROL), in_keys=CONTROLLER_KEYS, out_keys=["action"]
    )


@pytest.mark.parametrize(
    ("field", "value", "allowed"),
    [
        ("dx", 0.0, "> 0"),
        ("dy", -5.0, "> 0"),
        ("x_max", 0.0, "> 0"),
        ("y_max", -1.0, "> 0"),
        ("dtheta", 7.0, "divisor of 360"),
        ("dx", 50000.0, "(0, grid.x_max"),
    ],
)
def test_bad_grid_specs_fail_naming_the_key(field, value, allowed):
    spec = GridSpec(**{field: value})
    with pytest.raises(ConfigError) as err:
        spec.validate()
    assert f"grid.{field}" in str(err.value) and allowed in str(err.value)


def test_mirror_index_maps_each_slice_to_its_opposite():
    spec = GridSpec(dtheta=30)
    _, _, theta = spec.axes()
    mirror = spec.mirror_theta_index()
    wrapped = torch.remainder(theta + theta[mirror] + math.pi, 2 * math.pi) - math.pi
    assert torch.allclose(wrapped, torch.zeros_like(wrapped), atol=1e-5)


class GradedWrongWay(torch.nn.Module):
    """PROPORTIONAL, but beyond x = 20 km it turns back the more the farther ahead."""

    def forward(self, rel_pos, rel_heading, speed, set_velocity):
        heading, cmd_speed = proportional_command(rel_pos, set_velocity, LIMITS, CONTROL)
        x = rel_pos[..., 0]
        heading = torch.where(x > 20000, 1.6 + (x - 20000) / 10000, heading)
        return normalize_command(heading, cmd_speed, LIMITS)


def test_consistency_report_gives_a_verdict_and_the_worst_cells_first():
    # the job layer writes consistency.md; the checks above need none of it
    from rlctl.analysis.job import consistency_markdown

    def report_of(module):
        policy = TensorDictModule(module, in_keys=CONTROLLER_KEYS, out_keys=["action"])
        checks = run_checks(analyze_controller(policy, SPEC, LIMITS), ChecksSpec())
        report = {"grid_shape": list(SPEC.shape), "cells": 0, "seconds": 0.0, "checks": checks}
        return checks, consistency_markdown("planted", report)

    checks, md = report_of(GradedWrongWay())
    worst = checks["direction"]["worst_examples"]
    assert len(worst) == 5 and all(c["x"] == SPEC.x_max for c in worst)  # farthest = worst
    assert all(c["heading_deg"] > 90 for c in worst)
    verdict = next(line for line in md.splitlines() if line.startswith("**Verdict"))
    assert verdict.startswith("**Verdict: FAIL**") and "direction" in verdict
    assert "Worst direction cells" in md and "| 30.0 |" in md
    _, clean = report_of(Proportional(LIMITS, CONTROL))
    assert "**Verdict: PASS**: no cell flagged." in clean and "Worst" not in clean


def test_the_sustainable_closing_speed_is_the_relaxed_problems_and_an_optimal_command_reads_1():
    """Straight swarm: v_max - V_s for a drone behind its set point, V_s for one ahead (it
    can only let the swarm come, at +-90 deg), sqrt(v_max^2 - V_s^2) abeam, a brute-force
    earliest join off axis; and the relaxed optimum's velocity reads 1 where flyable."""
    analysis = analyze_controller(Proportional_policy(), SPEC, LIMITS)
    x, y, _ = SPEC.axes()
    sustained = analysis.sustained_closing
    ix0, iy0 = len(x) // 2, len(y) // 2
    v_max, v_s = LIMITS.v_max, LIMITS.swarm_speed
    assert sustained[0, iy0] == pytest.approx(v_max - v_s, rel=1e-4)  # drone behind
    assert sustained[-1, iy0] == pytest.approx(v_s, rel=1e-4)  # drone ahead
    assert sustained[ix0, 0] == pytest.approx(math.sqrt(v_max**2 - v_s**2), rel=1e-4)
    assert (sustained <= analysis.best_closing + 1e-3).all()  # never above an instant's bound
    for i, j in ((ix0 + 3, iy0 + 5), (ix0 - 7, iy0 + 2), (ix0 + 8, iy0 - 8)):  # off axis
        gap = -torch.stack((x[i], y[j])).double()  # drone -> set point
        # brute force: the first t at which the velocity that joins at t, V_s e_x + gap / t,
        # lies in the compliant half-disc; the sustained speed is |gap| / t
        t = torch.linspace(1.0, 3000.0, 600_000, dtype=torch.float64)
        u = torch.stack((v_s + gap[0] / t, gap[1] / t), -1)
        t_join = t[((u.norm(dim=-1) <= v_max) & (u[:, 0] >= 0)).nonzero()[0, 0]]
        assert sustained[i, j] == pytest.approx(float(gap.norm() / t_join), rel=1e-3)
    share = sustained_share(analysis)
    assert torch.isnan(share[ix0, iy0]).all() and not torch.isnan(share[ix0, 0]).any()
    plane = torch.stack(torch.meshgrid(x, y, indexing="ij"), -1)
    set_velocity = plane.new_tensor([v_s, 0.0]).expand_as(plane)
    u, _ = intercept_velocity(plane, set_velocity, v_max)  # the relaxed optimum's velocity
    closing = closing_speed(plane, u - set_velocity)
    fast = u.norm(dim=-1) >= LIMITS.v_min  # flyable as is (below v_min it is time-shared)
    fast[ix0, iy0] = False
    ratio = closing[fast] / sustained[fast]
    assert ratio.min() == pytest.approx(1.0, abs=1e-4) and ratio.max() == pytest.approx(
        1.0, abs=1e-4
    )
