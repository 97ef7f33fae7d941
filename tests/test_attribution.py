"""Who flew each step: the controller's own command, a safeguard rule, a supervisor zone."""

import torch

from rlctl.analysis.discrete import discretize
from rlctl.evaluate.runner import evaluate
from rlctl.policies.files import write_payload

from .conftest import COARSE, POLICY, eval_config


def _rows(*overrides):
    cfg = eval_config(
        "episodes=12", "record.episodes=0", "scenarios=[catch_up,spawn_ahead]", *overrides
    )
    rows, _ = evaluate(cfg)
    return rows


def test_shares_partition_the_steps_and_name_the_rule(tmp_path):
    grid = tmp_path / "grid.pt"
    write_payload(grid, discretize(POLICY, COARSE))
    rows = _rows(
        "controllers=[proportional,random+safeguards,rl,supervised]",
        f"policy={POLICY}",
        f"grid={grid}",
    )
    for r in rows:
        heading = r["own_share"] + r["direction_share"] + r["convergence_share"]
        assert abs(heading - 1.0) < 1e-9, r  # each step's heading: own, or one override
        if r["controller"] == "proportional":  # no safeguards: it flies itself
            assert r["own_share"] == 1.0 and r["speed_share"] == 0.0
        if r["controller"] == "supervised":
            assert 0.0 <= r["rl_zone_share"] <= r["own_share"] + 1e-9
        else:
            assert torch.isnan(torch.tensor(r["rl_zone_share"]))
    random = [r for r in rows if r["controller"] == "random+safeguards"]
    assert sum(r["direction_share"] for r in random) > 0  # random headings get overridden
    catch_up_rl = [r for r in rows if r["controller"] == "rl" and r["scenario"] == "catch_up"]
    assert min(r["own_share"] for r in catch_up_rl) < 1.0  # the safeguards fly part of it
