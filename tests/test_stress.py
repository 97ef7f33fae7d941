"""``rlctl stress``: each level is ``rlctl eval`` with one env key changed, its results
tabulated; a finished level is read back, not flown again; bad levels are refused up front.
In-process through ``rlctl.cli.main``."""

import csv

import pytest

import rlctl.apps.stress as stress_app
from rlctl.cli import main
from rlctl.evaluate.report import read_metrics_csv

TINY = [
    "episodes=4",
    "scenarios=[spawn_ahead,close_up]",
    "controllers=[proportional+safeguards,intercept]",
    "disturbances=[action_delay,roll_rate]",
    "levels.action_delay=[0,2]",
    "levels.roll_rate=[null,60]",
    "progress=false",
]


@pytest.fixture
def flights(monkeypatch):
    """The levels ``rlctl stress`` flies (the others it reads back or copies)."""
    flown = []

    def counted(cfg, overrides=None):
        flown.append((cfg.env.action_delay, cfg.env.roll_rate))
        return real(cfg, overrides)

    real = stress_app.evaluate
    monkeypatch.setattr(stress_app, "evaluate", counted)
    return flown


def _stress_rows(run_dir):
    with open(run_dir / "stress.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_each_level_is_rlctl_eval_with_one_key_changed(tmp_path, flights):
    main(["stress", *TINY, f"hydra.run.dir={tmp_path / 's'}"])
    main(["eval", *TINY[:3], "env.roll_rate=60", "record.episodes=0", "progress=false",
          f"hydra.run.dir={tmp_path / 'e'}"])  # fmt: skip
    level = tmp_path / "s" / "levels"
    assert (level / "roll_rate=60" / "metrics.csv").read_text() == (
        tmp_path / "e" / "metrics.csv"
    ).read_text()
    # the nominal level opens both tables and is flown once
    assert flights == [(0, None), (2, None), (0, 60.0)]
    nominal = (level / "action_delay=0" / "metrics.csv").read_text()
    assert (level / "roll_rate=null" / "metrics.csv").read_text() == nominal
    assert (level / "action_delay=2" / "metrics.csv").read_text() != nominal
    rows = _stress_rows(tmp_path / "s")
    assert len(rows) == 4 * 2 * 2  # levels x scenarios x controllers
    for row in rows:
        metrics = read_metrics_csv(level / f"{row['disturbance']}={row['level']}" / "metrics.csv")
        mine = [
            r
            for r in metrics
            if (r["scenario"], r["controller"]) == (row["scenario"], row["controller"])
        ]
        speed = sum(float(r["approach_speed"]) for r in mine) / len(mine)
        assert int(row["episodes"]) == 4 and float(row["mean_approach_speed"]) == pytest.approx(
            speed, rel=1e-5
        )
        assert int(row["violating_episodes"]) == sum(r["compliant"] == "0" for r in mine)
    table = (tmp_path / "s" / "stress.md").read_text()
    assert "## env.action_delay" in table and "| null | 60 |" in table
    assert (tmp_path / "s" / "stress.png").stat().st_size > 0


def test_an_interrupted_stress_run_finishes_with_the_same_files(tmp_path, flights, monkeypatch):
    run_dir = tmp_path / "s"
    main(["stress", *TINY, f"hydra.run.dir={run_dir}"])
    whole = (run_dir / "stress.csv").read_text(), (run_dir / "stress.md").read_text()
    # interrupted while flying roll_rate=60: its metrics not finished, no tables yet
    (run_dir / "levels" / "roll_rate=60" / ".rlctl-done").unlink()
    (run_dir / "levels" / "roll_rate=60" / "metrics.csv").write_text("scenario\n")
    for name in ("stress.csv", "stress.md"):
        (run_dir / name).unlink()
    flights.clear()
    main(["stress", *TINY, f"hydra.run.dir={run_dir}"])
    assert flights == [(0, 60.0)]
    assert ((run_dir / "stress.csv").read_text(), (run_dir / "stress.md").read_text()) == whole
    # another config in the same directory flies every level again
    flights.clear()
    main(["stress", *TINY, "episodes=3", f"hydra.run.dir={run_dir}"])
    assert flights == [(0, None), (2, None), (0, 60.0)]
    assert {int(r["episodes"]) for r in _stress_rows(run_dir)} == {3}
    # the same config under other code is flown again too
    flights.clear()
    other = {"git_commit": "0" * 40, "git_dirty": False, "packages": {}}
    monkeypatch.setattr(stress_app, "provenance", lambda: other)
    main(["stress", *TINY, "episodes=3", f"hydra.run.dir={run_dir}"])
    assert flights == [(0, None), (2, None), (0, 60.0)]


CASES = [
    (["disturbances=[v_min]"], "disturbances='v_min' is invalid: allowed keys of env among"),
    (["disturbances=[]"], "disturbances=[] is invalid: allowed a non-empty list"),
    (["+levels.v_min=[80]"], "levels.v_min=[80] is invalid: allowed a key among"),
    (["levels.action_delay=[0,1.5]"], "levels.action_delay=1.5 is invalid: allowed a value of"),
    (["levels.action_delay=[1,1]"], "levels.action_delay=[1, 1] is invalid: allowed no value"),
    (
        ["disturbances=[roll_rate]", "levels.roll_rate=[60,60.0]"],
        "levels.roll_rate=[60, 60.0] is invalid: allowed no value twice",
    ),
    (
        ["levels.action_delay=[0,-1]"],
        "levels.action_delay=-1 (as env.action_delay): env.action_delay=-1 is invalid",
    ),
    (  # the roll-rate guarantee on full_trajectory's spawns, as rlctl eval states it
        ["disturbances=[roll_rate]", "levels.roll_rate=[null,20]", "scenarios=[full_trajectory]"],
        "levels.roll_rate=20 (as env.roll_rate): env.roll_rate=20.0 is invalid: allowed >= 44.9",
    ),
    (["controllers=[proportionl]"], "proportionl"),
    (["disturbances=[action_delay,action_delay]"], "allowed each key once"),
    (["record.episodes=2"], "record.episodes=2 is invalid: allowed 0"),
]


@pytest.mark.parametrize(("argv", "message"), CASES, ids=[" ".join(a) for a, _ in CASES])
def test_a_bad_level_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys, argv, message):
    run_dir = tmp_path / "run"
    with pytest.raises(SystemExit) as exit_:
        main(["stress", "disturbances=[action_delay]", *argv, f"hydra.run.dir={run_dir}"])
    err = capsys.readouterr().err.strip()
    assert exit_.value.code == 2 and message in err, err
    assert "\n" not in err and "Traceback" not in err
    assert not run_dir.exists()
