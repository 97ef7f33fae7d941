"""INTERCEPT and the ``reference``: the closed forms of the straight-swarm intercept, its
compliance on every scenario, and a reference that keeps each episode's best member and
beats planted strategies that are not among its members."""

import math

import pytest
import torch

from rlctl.controllers.intercept import intercept_velocity
from rlctl.evaluate.batch import EpisodeBatch
from rlctl.evaluate.reference import best_of
from rlctl.evaluate.runner import evaluate

from .conftest import eval_config
from .planted import PLANTED, planted_policy
from .test_bounds import _controller, _episodes

LIM = eval_config().env


def _u(rel_pos):
    rel = torch.tensor([rel_pos], dtype=torch.float64)
    v = torch.tensor([[LIM.swarm_speed, 0.0]], dtype=torch.float64)
    return intercept_velocity(rel, v, LIM.v_max)


def test_intercept_velocity_closed_forms():
    """Set point dead ahead: full speed along the axis; dead behind: no along-track speed
    at all (lose ground at V_s); abeam: fly at v_max, closing at sqrt(v_max^2 - V_s^2)."""
    u, t = _u([-12000.0, 0.0])
    assert torch.allclose(u, torch.tensor([[LIM.v_max, 0.0]], dtype=torch.float64))
    assert t.item() == pytest.approx(12000 / (LIM.v_max - LIM.swarm_speed))
    u, t = _u([12000.0, 0.0])
    assert u.abs().max().item() < 1e-9 and t.item() == pytest.approx(12000 / LIM.swarm_speed)
    u, t = _u([0.0, 9000.0])
    assert u[0, 0].item() == pytest.approx(LIM.swarm_speed)
    closing = math.sqrt(LIM.v_max**2 - LIM.swarm_speed**2)
    assert u[0, 1].item() == pytest.approx(-closing)
    assert t.item() == pytest.approx(9000 / closing)


SCENARIOS = [
    *("catch_up", "spawn_ahead", "close_up", "full_trajectory", "turning", "train"),
    "out_of_domain",
]


@pytest.mark.parametrize("name", ["intercept", "intercept_axis"])
def test_intercept_is_compliant_and_joins_on_every_scenario(name):
    for scenario in SCENARIOS:
        m = _episodes(scenario, _controller(name, scenario), n=32)
        assert m["compliant"].all(), scenario
        assert m["success"].all(), scenario
        assert (m["time_to_join"] >= m["time_bound"]).all(), scenario


def test_intercept_under_the_safeguards_flies_inside_their_cone():
    """At its own 89.5 deg edge the direction rule would fly PROPORTIONAL's heading in its
    place (53 m/s on spawn_ahead, measured); inside the cone it is its own pilot."""
    cfg = eval_config(
        "episodes=8",
        "record.episodes=0",
        "scenarios=[spawn_ahead]",
        "controllers=[intercept,intercept+safeguards,proportional+safeguards]",
    )
    rows, _ = evaluate(cfg)
    by = {name: [r for r in rows if r["controller"] == name] for name in cfg.controllers}
    assert all(r["direction_share"] == 0.0 for r in by["intercept+safeguards"])
    guarded = sum(r["approach_speed"] for r in by["intercept+safeguards"])
    assert guarded > 1.2 * sum(r["approach_speed"] for r in by["proportional+safeguards"])


def _batch(speed, joined, compliant, time, length):
    n = len(speed)
    metrics = {
        "approach_speed": torch.tensor(speed, dtype=torch.float64),
        "success": torch.tensor(joined),
        "compliant": torch.tensor(compliant),
        "time_to_join": torch.tensor(time, dtype=torch.float64),
        "steps": torch.tensor([length] * n),
    }
    trace = torch.full((length + 1, 2), float(length))  # [T + 1, R]: the first 2 traced
    return EpisodeBatch(
        metrics, {"zigzag": trace.bool(), "speed": trace}, torch.tensor([length] * 2)
    )


def test_best_of_ranks_compliant_joins_first_then_speed_and_keeps_traces():
    nan = math.nan
    a = _batch([90.0, 50.0, 30.0], [True, False, False], [True, True, True], [100.0, nan, nan], 3)
    b = _batch([99.0, 60.0, 20.0], [True, True, False], [False, True, True], [90.0, 150.0, nan], 5)
    best = best_of([a, b], ["a", "b"], traced=torch.tensor([0, 1]))
    # a faster join that broke the constraint loses; a join beats no join; then speed
    assert best.flown_by == ["a", "b", "a"]
    assert best.metrics["approach_speed"].tolist() == [90.0, 60.0, 30.0]
    assert best.lengths.tolist() == [3, 5]
    assert best.traces["speed"].shape == (6, 2)  # padded to the longer member
    assert best.traces["speed"][:, 0].tolist() == [3.0] * 6  # a's, last row repeated
    assert best.traces["speed"][:, 1].tolist() == [5.0] * 6
    tie = best_of([a, a], ["first", "second"], traced=torch.tensor([0]))
    assert tie.flown_by == ["first"] * 3


def _with_planted(scenario: str, n: int):
    cfg = eval_config(f"scenarios=[{scenario}]", "controllers=[reference]", f"episodes={n}")
    cfg.record.episodes = 0
    cfg.optimal.candidates, cfg.optimal.horizon = 16, 20  # a cheaper MPC member
    cfg.controllers = ["reference", *cfg.reference_members, *PLANTED]
    lim, end = cfg.env.limits(), cfg.scenario[scenario].end_distance
    overrides = {
        name: (lambda s, seed, name=name: planted_policy(name, lim, cfg.control, end))
        for name in PLANTED
    }
    rows, _ = evaluate(cfg, overrides)
    by = {}
    for r in rows:
        by.setdefault(r["controller"], []).append(r)
    return cfg, by


def _time(row):
    ok = row["success"] and row["compliant"]
    return row["time_to_join"] if ok else math.inf


@pytest.mark.slow  # the MPC member over 2 scenarios (catch_up, turning: reference.md)
@pytest.mark.parametrize("scenario", ["spawn_ahead", "full_trajectory"])
def test_the_reference_keeps_each_episodes_best_member_and_beats_planted_ones(scenario):
    cfg, by = _with_planted(scenario, n=24)
    ref = by["reference"]
    assert all(r["compliant"] and r["success"] for r in ref)
    for i, row in enumerate(ref):
        members = {m: by[m][i] for m in cfg.reference_members}
        assert _time(row) == min(_time(r) for r in members.values())
        flown = members[row["flown_by"]]
        assert flown["approach_speed"] == row["approach_speed"]
        assert row["time_to_join"] >= row["time_bound"]
    speed = sum(r["approach_speed"] for r in ref) / len(ref)
    for name in ("weave", "fall_back"):
        planted = by[name]
        assert speed >= sum(r["approach_speed"] for r in planted) / len(planted)
        # not the optimum: per episode a planted strategy may win, but never by much
        worst = max(_time(r) / _time(p) for p, r in zip(planted, ref, strict=True))
        assert worst <= 1.10, (name, worst)  # measured: 1.08 on full_trajectory


def test_a_reference_run_says_who_flew_each_episode_in_every_output(tmp_path):
    """metrics.csv's flown_by, summary.md's row and eval.rrd's series names (cheap members:
    no MPC)."""
    # the job layer and the rerun reader: this test only
    from rerun.chunk import RrdReader

    from rlctl.evaluate.job import run_eval
    from rlctl.evaluate.report import read_metrics_csv

    members = "reference_members=[proportional,intercept_axis]"
    cfg = eval_config("scenarios=[spawn_ahead]", "controllers=[reference]", members)
    cfg.episodes, cfg.record.episodes = 4, 4
    summary = run_eval(cfg, tmp_path)
    rows = read_metrics_csv(tmp_path / "metrics.csv")
    assert [r["flown_by"] for r in rows] == ["intercept_axis"] * 4  # ahead: it backs off faster
    assert summary["spawn_ahead"]["reference"]["flown_by"] == {"intercept_axis": 1.0}
    assert "| flown by (% of episodes) | intercept_axis 100 |" in (
        (tmp_path / "summary.md").read_text()
    )
    names = set()
    for chunk in RrdReader(tmp_path / "eval.rrd").store().stream():
        for column in chunk.to_record_batch().to_pylist():
            names |= {str(v) for v in column.values() if "flown by" in str(v)}
    assert any("spawn_ahead/reference/ep0 (flown by intercept_axis)" in n for n in names)
