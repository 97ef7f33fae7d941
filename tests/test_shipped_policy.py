"""The shipped trained policy reproduces the paper's headline on spawn_ahead."""

from pathlib import Path

import pytest

from rlctl.evaluate.report import summarize
from rlctl.evaluate.runner import evaluate

from .conftest import eval_config

pytestmark = pytest.mark.slow  # 300 episodes per shipped policy and scenario pair

POLICIES = Path(__file__).resolve().parents[1] / "experiments" / "policies"
SHIPPED = sorted(POLICIES.glob("*.pt"))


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
    assert s["rl"]["mean_approach_speed"] >= 1.5 * s["proportional"]["mean_approach_speed"]
    assert s["rl"]["mean_zigzags"] > 0


def test_a_policy_is_shipped():
    assert SHIPPED, f"no trained policy under {POLICIES}"
