"""``rlctl compare`` reads only whole runs: a damaged metrics.csv is refused, with its reason."""

import pytest

from rlctl.compare import plots
from rlctl.compare.runs import CompareError, Run, discover, group_runs
from rlctl.compare.table import ALL_GROUPS, comparison_rows, markdown, per_run_markdown
from rlctl.evaluate.report import CSV_COLUMNS

ROW = "spawn_ahead,proportional,proportional,{i},0,53.2,1,300,0,1,1400,0,300,0,1,0,0,0,,12000,80,0"


def _run(path, rows: list[str], episodes=2):
    (path / ".hydra").mkdir(parents=True)
    (path / ".hydra" / "config.yaml").write_text(f"episodes: {episodes}\nseed: 0\n")
    (path / "metrics.csv").write_text("\n".join([",".join(CSV_COLUMNS), *rows]) + "\n")
    return path


def test_a_whole_run_is_read(tmp_path):
    runs, skipped = discover([_run(tmp_path / "ok", [ROW.format(i=0), ROW.format(i=1)])])
    assert len(runs) == 1 and len(runs[0].metrics) == 2 and not skipped


@pytest.mark.parametrize(
    ("rows", "message"),
    [
        ([ROW.format(i=0), ROW.format(i=1)[:20]], "line 3 is incomplete or damaged"),
        ([ROW.format(i=0)], "expected 2"),
        ([ROW.format(i=0), ROW.format(i=1).replace("53.2", "fast")], "line 3"),
        ([ROW.format(i=0), ROW.format(i=1) + ",extra"], "line 3"),
        ([ROW.format(i=0), ROW.format(i=1).replace(",1,300,0,1,", ",1,,0,1,")], "line 3"),
        ([ROW.format(i=0), ROW.format(i=1).replace(",1,300,0,1,", ",yes,300,0,1,")], "line 3"),
        (
            [ROW.format(i=0), ROW.format(i=1).replace(",300,0,1,0,0,0,", ",300,0,x,0,0,0,")],
            "line 3",
        ),
    ],
)
def test_a_damaged_run_is_refused_naming_why(tmp_path, rows, message):
    with pytest.raises(CompareError, match=message):
        discover([_run(tmp_path / "bad", rows)])


def test_in_a_sweep_a_damaged_job_is_listed_and_the_others_compared(tmp_path):
    _run(tmp_path / "sweep" / "0", [ROW.format(i=0), ROW.format(i=1)])
    job = _run(tmp_path / "sweep" / "1", [ROW.format(i=0), ROW.format(i=1)])
    (job / "metrics.csv").write_bytes(b"\x00\xffgarbage")
    runs, skipped = discover([tmp_path / "sweep"])
    assert [r.id for r in runs] == ["0"] and len(skipped) == 1 and "sweep/1" in skipped[0]


def test_a_file_is_not_a_run_directory(tmp_path):
    (tmp_path / "f.csv").write_text("x")
    with pytest.raises(CompareError, match="a file, not a run or sweep directory"):
        discover([tmp_path / "f.csv"])


def test_a_run_from_before_the_attribution_columns_still_compares(tmp_path):
    newer = ("start_distance", "time_bound", "turns_seen")
    old_header = [c for c in CSV_COLUMNS if not c.endswith("_share") and c not in newer]
    path = _run(tmp_path / "old", [])
    rows = [ROW.format(i=i).rsplit(",", 8)[0] for i in range(2)]
    (path / "metrics.csv").write_text("\n".join([",".join(old_header), *rows]) + "\n")
    runs, _ = discover([path])
    assert len(runs[0].metrics) == 2


def _experiment_run(path, experiment: str, gamma: float, rl_speed: float):
    """A run launched with ``experiment=...``: its gamma differs, the baseline does not."""
    (path / ".hydra").mkdir(parents=True)
    (path / ".hydra" / "config.yaml").write_text(f"episodes: 2\nseed: 0\nalgo:\n  gamma: {gamma}\n")
    (path / ".hydra" / "overrides.yaml").write_text(f"- experiment={experiment}\n- seed=0\n")
    rl = ROW.replace("proportional", "rl").replace("53.2", str(rl_speed))
    rows = [ROW.format(i=0), ROW.format(i=1), rl.format(i=0), rl.format(i=1)]
    (path / "metrics.csv").write_text("\n".join([",".join(CSV_COLUMNS), *rows]) + "\n")


def test_groups_are_named_by_experiment_and_a_shared_baseline_is_shown_once(tmp_path):

    _experiment_run(tmp_path / "a", "fast", 0.9, 90.0)
    _experiment_run(tmp_path / "b", "slow", 0.99, 70.0)
    runs, _ = discover([tmp_path / "a", tmp_path / "b"])
    keys, groups = group_runs(runs)
    assert keys == ["experiment"] and set(groups) == {"experiment=fast", "experiment=slow"}
    rows = comparison_rows(groups)
    baseline = [r for r in rows if r["controller"] == "proportional"]
    assert len(baseline) == 1 and baseline[0]["group"] == ALL_GROUPS
    rl = {r["group"]: r["mean_approach_speed"] for r in rows if r["controller"] == "rl"}
    assert rl == {"experiment=fast": 90.0, "experiment=slow": 70.0}


def test_who_flew_is_averaged_and_every_run_is_shown(tmp_path):
    """A learned controller's own-command share (the rest is the safeguards') reaches the
    table, and each run's own numbers are listed, not only the IQM across them."""
    for name, share, speed in (("a", 0.5, 90.0), ("b", 0.25, 70.0)):
        rl = ROW.replace("proportional", "rl").replace("53.2", str(speed))
        rl = rl.replace(",300,0,1,0,0,0,,", f",300,0,{share},0,0,0,,")
        if name == "b":  # one episode of run b breaks the direction constraint
            rl = rl.replace(",1,300,0,1,1400,", ",1,300,{v},{c},1400,")
        rows = [rl.format(i=0, v=2, c=0), rl.format(i=1, v=0, c=1)]
        _run(tmp_path / "sweep" / name, rows)
    runs, _ = discover([tmp_path / "sweep"])
    _, groups = group_runs(runs)
    (row,) = comparison_rows(groups)
    assert row["own_share"] == pytest.approx(0.375)
    text = markdown([row], [], [], [], per_run=per_run_markdown(groups))
    assert "| 37.5 % |" in text
    assert "| run a | 90.0 (50.0 %) |" in text
    assert "| run b | × 1 violating: 70.0 (25.0 %) |" in text


def test_the_figure_has_a_learning_curve_panel_only_when_a_run_trained(monkeypatch, tmp_path):
    panels = []
    monkeypatch.setattr(plots, "save_figure", lambda fig, path, dpi: panels.append(len(fig.axes)))
    metrics = [{"scenario": s, "controller": "rl", "approach_speed": "90.0"} for s in "ab"]
    evaluated = Run(tmp_path, "e", {}, metrics)
    trained = Run(tmp_path, "t", {}, metrics, [{"frames": "256", "eval_approach_speed": "80.0"}])
    plots.comparison_figure(tmp_path / "x.png", {"eval": [evaluated]})
    plots.comparison_figure(tmp_path / "y.png", {"eval": [evaluated], "train": [trained]})
    assert panels == [2, 3]  # the curves panel comes first, only with a trained run
