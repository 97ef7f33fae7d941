"""The shipped trained policies: compliant on spawn_ahead, faster than the tuned
PROPORTIONAL by the margin their READMEs claim (heading-only + safeguards 1.5x; the
full-action one only just, and slower than it on catch_up: see its README)."""

from pathlib import Path

import pytest

from rlctl.evaluate.report import summarize
from rlctl.evaluate.runner import evaluate

from .conftest import eval_config

pytestmark = pytest.mark.slow  # 300 episodes per shipped policy and scenario pair

POLICIES = Path(__file__).resolve().parents[1] / "experiments" / "policies"
SHIPPED = sorted(POLICIES.glob("*.pt"))


CLAIMED_RATIO = {"sac_heading_safeguards": 1.5, "sac_full_action": 1.0}
"""Spawn-ahead approach speed / the tuned PROPORTIONAL's, as each policy's README states."""


@pytest.mark.parametrize("policy", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_policy_is_compliant_and_beats_proportional_by_zigzagging(policy):
    cfg = eval_config(
        "episodes=300",
        "scenarios=[spawn_ahead]",
        "controllers=[rl,proportional]",
        f"policy={policy}",
        "record.episodes=0",
    )
    rows, _ = evaluate(cfg)
    s = summarize(rows)["spawn_ahead"]
    assert s["rl"]["compliant"] and s["rl"]["success_rate"] == 1.0
    ratio = CLAIMED_RATIO[policy.stem]
    assert s["rl"]["mean_approach_speed"] >= ratio * s["proportional"]["mean_approach_speed"]
    assert s["rl"]["mean_zigzags"] > 0


def test_a_policy_is_shipped():
    assert SHIPPED, f"no trained policy under {POLICIES}"
