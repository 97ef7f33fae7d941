"""Sweeps (Hydra multirun, joblib), failed jobs, ``rlctl compare`` and ``rlctl view``."""

import csv
import math
import re
import shutil
import subprocess
from pathlib import Path
from statistics import mean

import numpy as np
import pytest
import scipy.stats
from rerun.chunk import RrdReader

from rlctl.compare.job import run_compare
from rlctl.compare.runs import CompareError
from rlctl.compare.stats import iqm_ci, probability_of_improvement
from rlctl.evaluate.report import read_metrics_csv

from .conftest import RLCTL, ROOT, blueprint_queries
from .conftest import TINY_TRAIN as TINY

pytestmark = pytest.mark.slow  # end-to-end through the CLI: minutes, not seconds

SWEEP_TINY = [a for a in TINY if not a.startswith("collector.total_frames")] + [
    "collector.total_frames=512"
]


def _rlctl(*args, check=True):
    run = subprocess.run([RLCTL, *args], capture_output=True, text=True, cwd=ROOT, timeout=900)
    if check:
        assert run.returncode == 0, run.stderr[-3000:]
    return run


@pytest.fixture(scope="module")
def sweep_run(tmp_path_factory):
    """Four jobs on two joblib processes; (sweep directory, the run's stderr)."""
    sweep_dir = tmp_path_factory.mktemp("sweep") / "s"
    run = _rlctl(
        "train",
        "-m",
        "experiment=sac_full_action,sac_heading_safeguards",
        "seed=0,1",
        "hydra/launcher=joblib",
        "hydra.launcher.n_jobs=2",
        *[a for a in SWEEP_TINY if a != "progress=false"],
        f"hydra.sweep.dir={sweep_dir}",
    )
    return sweep_dir, run.stderr


@pytest.fixture(scope="module")
def sweep(sweep_run):
    return sweep_run[0]


def test_each_sweep_job_prints_whole_progress_lines_naming_it(sweep_run):
    """Two jobs at once share stderr: no carriage-return redraws, each line names its job
    and overrides, and every job reports both phases to their end."""
    stderr = sweep_run[1]
    assert "\r" not in stderr
    lines = [line for line in stderr.splitlines() if " frame [" in line]  # progress lines
    assert lines and all(re.match(r"job [0-3] \(experiment=sac_\w+,seed=[01]", x) for x in lines)
    for job in range(4):
        mine = [x for x in lines if x.startswith(f"job {job} ")]
        assert any(" random actions: 100% 256/256 frame " in x for x in mine), mine
        assert any(" train: 100% 512/512 frame " in x for x in mine), mine


def test_multirun_gives_each_job_its_run_directory(sweep):
    jobs = sorted(p.name for p in sweep.iterdir() if (p / ".hydra").is_dir())
    assert jobs == ["0", "1", "2", "3"]
    for job in jobs:
        assert (sweep / job / "eval" / "metrics.csv").exists()
    assert "0 of 4 jobs not ok" in (sweep / "sweep.md").read_text()


def test_compare_groups_by_variant_and_matches_the_runs(sweep):
    out = run_compare([sweep], recording=True)
    rows = list(csv.DictReader((out / "compare.csv").read_text().splitlines()))
    rl = {r["group"]: r for r in rows if r["controller"] == "rl"}
    # each experiment sets its variant and entropy target: the experiment names the group
    labels = {
        "full_action": "experiment=sac_full_action",
        "heading_safeguards": "experiment=sac_heading_safeguards",
    }
    assert set(rl) == set(labels.values())
    variant_of = {
        job.name: "full_action"
        if "full_action" in (job / ".hydra/overrides.yaml").read_text()
        else "heading_safeguards"
        for job in sweep.iterdir()
        if (job / ".hydra").is_dir()
    }
    for variant in ("full_action", "heading_safeguards"):
        per_run = [
            mean(
                float(r["approach_speed"])
                for r in read_metrics_csv(sweep / j / "eval/metrics.csv")
                if r["controller"] == "rl"
            )
            for j, v in variant_of.items()
            if v == variant
        ]
        row = rl[labels[variant]]
        assert int(row["runs"]) == 2
        assert math.isclose(float(row["mean_approach_speed"]), mean(per_run), rel_tol=1e-9)
        iqm, low, high = iqm_ci(per_run)
        assert math.isclose(float(row["iqm_approach_speed"]), iqm, rel_tol=1e-9)
        assert float(row["ci95_low"]) == low and float(row["ci95_high"]) == high
    paths = {str(p) for p in RrdReader(out / "compare.rrd").store().schema().entity_paths()}
    assert {"/runs/0/learning/eval_approach_speed", "/runs/3/learning/eval_approach_speed"} <= paths
    assert any(p.startswith("/runs/2/trajectories/spawn_ahead/rl/ep0/") for p in paths)
    listed = [q for view in blueprint_queries(out / "compare.rrd") for q in view]
    listed = [q.removeprefix("+ ") for q in listed if q not in ("$origin/**", "+ /runs/**")]
    curves = {p for p in paths if "/learning/" in p}
    assert listed and set(listed) == curves  # every curve listed, no panel empty on open
    assert (out / "compare.png").stat().st_size > 0
    text = (out / "compare.md").read_text()
    assert "Fewer than 3 runs (seeds) in: " in text  # 2 per group
    improvement = text.split("## Probability of improvement")[1]
    for label in labels.values():  # rl against the baseline every job evaluated
        assert f"| {label} | spawn_ahead | rl | proportional | 2 |" in improvement


def test_iqm_and_its_bootstrap_interval_across_runs():
    runs = [50.0, 52.0, 53.0, 55.0, 56.0, 58.0, 61.0, 200.0]  # one lucky seed
    iqm, low, high = iqm_ci(runs)
    assert iqm == pytest.approx(scipy.stats.trim_mean(runs, 0.25))  # the middle half
    assert iqm < mean(runs) and low < iqm < high < 200.0
    assert iqm_ci(runs) == (iqm, low, high)  # the resampling is seeded
    assert iqm_ci([5.0]) == (5.0, None, None)


def test_probability_of_improvement_counts_pairs_of_runs_ties_half():
    assert probability_of_improvement([3.0, 4.0, 5.0], [1.0, 2.0])[0] == 1.0
    assert probability_of_improvement([1.0, 2.0], [3.0, 3.5])[0] == 0.0
    p, low, high = probability_of_improvement([1.0, 2.0, 3.0], [2.0, 2.0, 2.0])
    assert p == 0.5 and low < 0.5 < high  # one seed above, one tied, one below
    # the Mann-Whitney U statistic over the n m pairs, as rliable computes it per task
    x, y = [51.0, 55.0, 60.0, 49.0, 58.0], [50.0, 53.0, 57.0]
    u = scipy.stats.mannwhitneyu(x, y).statistic
    assert probability_of_improvement(x, y)[0] == pytest.approx(u / (len(x) * len(y)))
    assert probability_of_improvement(x, y) == probability_of_improvement(x, y)  # seeded
    assert probability_of_improvement([5.0], [1.0, 2.0])[1:] == (None, None)


def test_a_failed_job_is_reported_and_the_others_keep_their_results(tmp_path):
    sweep_dir = tmp_path / "s"
    _rlctl("train", "-m", "optim.lr=0.001,-1", *SWEEP_TINY, f"hydra.sweep.dir={sweep_dir}")
    report = (sweep_dir / "sweep.md").read_text()
    assert "1 of 2 jobs not ok" in report and "optim.lr=-1.0 is invalid" in report
    assert (sweep_dir / "1" / "FAILED").exists()
    assert (sweep_dir / "0" / "eval" / "metrics.csv").exists()
    out = run_compare([sweep_dir], recording=False)
    assert "Skipped" in (out / "compare.md").read_text()


def test_compare_bad_inputs_fail_clearly_and_write_nothing(tmp_path, sweep):
    (tmp_path / "empty").mkdir()
    with pytest.raises(CompareError, match="no run directories"):
        run_compare([tmp_path / "empty"])
    broken = tmp_path / "broken"
    shutil.copytree(sweep / "0", broken, ignore=shutil.ignore_patterns("eval"))
    with pytest.raises(CompareError, match="without eval/metrics.csv"):
        run_compare([broken])
    a, b = tmp_path / "a", tmp_path / "b"
    for run_dir, v_max in ((a, 200), (b, 180)):
        _rlctl(
            "eval",
            "controllers=[proportional]",
            "scenarios=[catch_up]",
            "episodes=4",
            f"env.v_max={v_max}",
            "progress=false",
            "record.episodes=0",
            f"hydra.run.dir={run_dir}",
        )
    run = _rlctl("compare", str(a), str(b), "--out", str(tmp_path / "cmp"), check=False)
    assert run.returncode == 2 and "env.v_max" in run.stderr
    assert not (tmp_path / "cmp").exists()
    run_compare([a, b], tmp_path / "cmp", allow_mixed_env=True, recording=False)
    assert (
        "Warning: runs differ in environment parameters"
        in (tmp_path / "cmp/compare.md").read_text()
    )


@pytest.mark.parametrize(
    ("override", "target"),
    [
        ("hydra/launcher=slurm", "SlurmLauncher"),
        ("hydra/launcher=ray", "RayLauncher"),
        ("hparams_search=sac_optuna", "OptunaSweeper"),
    ],
)
def test_cluster_launchers_and_optuna_compose(override, target):
    out = _rlctl("train", override, "--cfg", "hydra").stdout
    assert target in out


def test_optuna_sweep_maximises_the_returned_metric(tmp_path):
    sweep_dir = tmp_path / "opt"
    _rlctl(
        "train",
        "-m",
        "hparams_search=sac_optuna",
        "hydra.sweeper.n_trials=2",
        *SWEEP_TINY,
        f"hydra.sweep.dir={sweep_dir}",
    )
    results = (sweep_dir / "optimization_results.yaml").read_text()
    assert "best_value" in results and "best_params" in results


@pytest.mark.skipif(
    not list(Path("/usr/share/vulkan/icd.d").glob("*.json")),
    reason="no Vulkan driver (.ci/run installs Debian's mesa-vulkan-drivers)",
)
def test_view_finds_recordings_and_a_headless_screenshot_is_not_blank(sweep, tmp_path):
    from PIL import Image

    from rlctl.apps.view import recordings, screenshot, viewer_command

    files = recordings(sweep / "0")
    assert any(f.name == "eval.rrd" for f in files)
    assert viewer_command(files, web=True)[3:6] == ["--web-viewer", "--bind", "127.0.0.1"]
    eval_rrd = [sweep / "0" / "eval" / "eval.rrd"]
    shot = screenshot(eval_rrd, tmp_path / "shot.png", port=9931, at=("step", 20))
    image = np.asarray(Image.open(shot).convert("RGB"))
    assert image.shape[0] > 100 and image.std() > 5
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 50
    with pytest.raises(SystemExit, match="--at nowhere=3: .*no timeline"):
        screenshot(eval_rrd, tmp_path / "bad.png", port=9932, at=("nowhere", 3))


def test_view_without_a_graphics_driver_says_what_to_install(monkeypatch, tmp_path):
    from rerun.experimental import ViewerClient

    from rlctl.apps.view import screenshot

    def no_driver(**kwargs):
        raise ConnectionError("viewer exited: panicked at 'no adapter'")

    monkeypatch.setattr(ViewerClient, "spawn", no_driver)
    with pytest.raises(SystemExit, match="apt-get install mesa-vulkan-drivers"):
        screenshot([tmp_path / "eval.rrd"], tmp_path / "shot.png")
