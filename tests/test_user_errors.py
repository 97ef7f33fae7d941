"""Bad input to any command: one line naming key, value and what is allowed; exit status 2;
nothing written or changed. In-process through ``rlctl.cli.main``, the console script's code."""

import contextlib
import importlib.util
import subprocess
import sys

import pytest
import torch

from rlctl.apps.preflight import (
    _resume_overrides,
    _value,
    check_optional_groups,
    lock_dir,
    lock_run_dir,
)
from rlctl.cli import main
from rlctl.policies.files import read_policy, write_payload
from rlctl.schema.checks import ConfigError
from rlctl.train.checkpoint import latest_checkpoint, restore_best_policy, save_checkpoint

from .conftest import POLICY, RLCTL

CASES = [
    (["eval", "env.v_min=300"], "env.v_min=300.0 is invalid: allowed < env.v_max"),
    (["eval", "env.v_max=inf"], "env.v_max=inf is invalid: allowed a finite number"),
    (["eval", "env.dt=nan"], "env.dt=nan is invalid"),
    (["eval", "+env.vmin=80"], "env.vmin=80 is invalid: allowed a key of"),
    (["eval", "env.warp=1"], "Key 'warp' not in 'EnvSpec'"),
    (["eval", "env.dt=fast"], "could not be converted to Float"),
    (["eval", "env.roll_rate=0"], "env.roll_rate=0.0 is invalid: allowed > 0 deg/s and finite"),
    (["eval", "env.action_delay=-1"], "env.action_delay=-1 is invalid: allowed >= 0 control"),
    (
        ["eval", "env.action_delay=2", "scenarios=[turning]"],
        "scenario.turning.rel_heading=[-90.0, 90.0] is invalid: allowed within +-80 deg",
    ),
    (
        ["eval", "env.action_delay=1", "supervisor.trust_map=x.pt", "scenarios=[catch_up]"],
        "env.action_delay=1 is invalid: allowed 0 with supervisor.trust_map",
    ),
    (["eval", "env.wind_speed=-1"], "env.wind_speed=-1.0 is invalid: allowed >= 0 m/s"),
    (["eval", "env.direction_constraint=nose"], "allowed heading or ground_track"),
    (
        ["eval", "env.wind_speed=70"],
        "env.wind_speed=70.0 is invalid: allowed <= 60.00 m/s: the wind",
    ),
    (
        [
            "eval",
            "env.wind_speed=15",
            "env.direction_constraint=ground_track",
            "scenarios=[catch_up]",
        ],
        "env.wind_speed=15.0 is invalid: allowed <= 12.09 m/s on scenario.catch_up with",
    ),
    (
        [
            "eval",
            "env.wind_speed=14",
            "env.direction_constraint=ground_track",
            "control.cone_margin=20",
            "scenarios=[catch_up]",
        ],
        "that is with control.cone_margin=10, the margin the policy or grid file's safeguards",
    ),
    (
        ["eval", "env.fix_interval=2", "supervisor.trust_map=x.pt", "scenarios=[catch_up]"],
        "env.fix_interval=2 is invalid: allowed 1 with supervisor.trust_map",
    ),
    (
        ["eval", "env.roll_rate=60", "scenarios=[turning]"],
        "env.roll_rate=60.0 is invalid: allowed >= 1053.6 deg/s: on scenario.turning's",
    ),
    (
        ["eval", "env.roll_rate=60", "scenarios=[full_trajectory]"],
        "scenario.full_trajectory.rel_heading=[-90.0, 90.0] is invalid: allowed within +-88.75",
    ),
    (["eval", "controllers=[magic]"], "controllers='magic' is invalid: allowed one of"),
    (["eval", "controllers=[]"], "controllers=[] is invalid: allowed a non-empty list"),
    (["eval", "controllers=[optimal+safeguards]"], "controllers='optimal+safeguards'"),
    (
        ["eval", "controllers=[reference]", "reference_members=[rl]"],
        "reference_members='rl' is invalid: allowed one of",
    ),
    (["eval", "controllers=[reference]", "reference_members=[]"], "reference_members=[] is"),
    (["eval", "controllers=[rl]", "policy=null"], "policy=None is invalid: allowed a policy file"),
    (["eval", "controllers=[rl]", "policy=/no/such.pt"], "/no/such.pt: no such file"),
    (["eval", "controllers=[grid]", f"grid={POLICY}"], "format 'rlctl-policy-1', expected"),
    (["eval", "scenarios=[nowhere]"], "scenarios='nowhere' is invalid"),
    (["eval", "batch_size=0"], "batch_size=0 is invalid: allowed >= 1"),
    (["eval", "workers=-1"], "workers=-1 is invalid: allowed >= 0 (0 = one per CPU core)"),
    (["eval", "controllers=[pursuit,rl,pursuit]"], "allowed no duplicates"),
    (["eval", "safeguards.handoff_gain=0"], "safeguards.handoff_gain=0.0 is invalid: allowed null"),
    (
        ["eval", "control.cone_margin=90"],
        "control.cone_margin=90.0 is invalid: allowed in (0.0573, 90)",
    ),
    (["eval", "env.num_envs=64"], "env.num_envs was renamed: use batch_size"),
    (["eval", "safeguards.margin=5"], "safeguards.margin was renamed: use control.cone_margin"),
    (["eval", "supervisor.zones.0.distance=[0,1000]"], "supervisor.zones: no zone covers"),
    (["eval", "env.airframe=F16"], "env.airframe='F16' is invalid: allowed point or A4"),
    (["eval", "env.airframe=A4", "env.compile=true"], "allowed false with env.airframe=A4"),
    (["eval", "env.airframe=A4", "env.roll_rate=60"], "allowed null with env.airframe=A4"),
    (["eval", "env.airframe=A4", "env.dt=0.004"], "allowed a multiple of 1/120 s with env"),
    (["eval", "env.airframe=A4", "env.wind_speed=5"], "allowed 0 with env.airframe=A4 (still"),
    (["train", "env.airframe=A4"], "env.airframe='A4' is invalid: allowed point (a JSBSim"),
    (["train", "algo.name=a2c"], "algo.name='a2c' is invalid"),
    (["train", "optim.lr=0"], "optim.lr=0.0 is invalid: allowed > 0"),
    (["train", "collector.frames_per_batch=100"], "a multiple of collector.num_envs=64"),
    (["train", "algo=ppo", "algo.tau=0.1"], "Could not override 'algo.tau'"),
    (["train", "resume=/no/such/run"], "allowed the resumed run directory '/no/such/run'"),
    (["analyze"], "exactly one of policy=PATH or controller=NAME"),
    (["analyze", "controller=optimal"], "controller='optimal' is invalid: allowed one of"),
    (["analyze", "controller=proportional", "grid.dtheta=7"], "grid.dtheta=7.0 is invalid"),
    (["discretize"], "policy=None is invalid"),
    (["discretize", "policy=/no/such.pt"], "/no/such.pt: no such file"),
    (["export-c", f"grid={POLICY}"], "expected 'rlctl-grid-1'"),
    (["export-c", "grid=x.pt", "prefix=1bad"], "prefix='1bad' is invalid: allowed a C identifier"),
    (["reproduce", "policy=/no/such.pt"], "/no/such.pt: no such file"),
    (["eval", "env.a_max=0"], "env.a_max=0.0 is invalid: allowed > 0"),
    (["eval", "control.cone_margin=0.05"], "cone_margin=0.05 is invalid: allowed in (0.0573"),
    (["train", "collector.backend=spark"], "collector.backend='spark' is invalid: allowed one of"),
    (
        ["train", "collector.backend=ray", "collector.ray.address=127.0.0.1:1"],
        "collector.ray.address='127.0.0.1:1' is invalid: allowed a running Ray cluster's",
    ),
    (["eval", "env.dt=10", "env.substeps=8"], "env.substeps=8 is invalid: allowed >= 9"),
    (["eval", "device=gpu"], "device='gpu' is invalid: allowed cpu, cuda, cuda:N or auto"),
    (["train", "device=cuda:99"], "device='cuda:99' is invalid: allowed "),
    (["train", "env.dt=10", "env.substeps=1"], "env.substeps=1 is invalid: allowed >= 2"),
    (["eval", "env.a_lat_max=-1"], "env.a_lat_max=-1.0 is invalid"),
    (["eval", "env.substeps=0"], "env.substeps=0 is invalid: allowed >= 1"),
    (["eval", "env.max_steps=0"], "env.max_steps=0 is invalid"),
    (["eval", "env.swarm_speed=300"], "env.swarm_speed=300.0 is invalid: allowed within"),
    (["eval", "env.distance_scale=0"], "env.distance_scale=0.0 is invalid"),
    (["eval", "scenario.catch_up.along=[5,1]"], "scenario.catch_up.along=[5.0, 1.0]"),
    (
        ["eval", "scenarios=[train]", "scenario.train.rel_heading=[-100,0]"],
        "scenario.train.rel_heading",
    ),
    (
        ["eval", "scenarios=[train]", "scenario.train.speed=[10,20]"],
        "scenario.train.speed=[10.0, 20.0]",
    ),
    (["eval", "scenario.close_up.end_distance=0"], "scenario.close_up.end_distance=0.0"),
    (
        ["eval", "scenarios=[train]", "scenario.train.offset_max=-1"],
        "scenario.train.offset_max=-1.0",
    ),
    (
        ["eval", "scenarios=[train]", "scenario.train.max_distance=100"],
        "> the farthest spawn distance",
    ),
    (
        ["eval", "scenarios=[train]", "scenario.train.swarm.turns=[0,200]"],
        "scenario.train.swarm.turns",
    ),
    (
        ["eval", "scenarios=[train]", "scenario.train.swarm.turn_angle=[0,400]"],
        "scenario.train.swarm.turn_angle",
    ),
    (
        ["eval", "scenarios=[train]", "scenario.train.swarm.curve_radius_min=500"],
        "curve_radius_min=500.0",
    ),
    (["eval", "control.gain=0"], "control.gain=0.0 is invalid: allowed > 0"),
    (["eval", "safeguards.gain=-1"], "safeguards.gain=-1.0 is invalid: allowed > 0"),
    (["eval", "safeguards.progress_ratio=0"], "safeguards.progress_ratio=0.0 is invalid"),
    (["eval", "safeguards.speed_band=-5"], "safeguards.speed_band=-5.0 is invalid"),
    (
        ["eval", "scenarios=[turning]", "scenario.turning.swarm.turn_radius=[500,900]"],
        "radii >= 933 m, set by swarm_speed * v_max / a_lat_max",
    ),
    (
        ["eval", "scenarios=[train]", "scenario.train.swarm.turn_radius=[3000,9000]"],
        "radii >= 5295 m, set by the outer set point",
    ),
    (["eval", "scenarios=[close_up]", "scenario.close_up.end_distance=1400"], "lies beyond it"),
    (["eval", "optimal.candidates=1"], "optimal.candidates=1 is invalid: allowed >= 2"),
    (["eval", "optimal.max_heading=95"], "optimal.max_heading=95.0 is invalid"),
    (["eval", "optimal.coarse_substeps=0"], "optimal.coarse_substeps=0 is invalid: allowed >= 1"),
    (["eval", "record.episodes=-1"], "record.episodes=-1 is invalid"),
    (
        ["eval", "record.video=true", "record.episodes=0"],
        "record.episodes=0 is invalid: allowed >= 1 with record.video=true",
    ),
    (["eval", "zigzag_threshold=-1"], "zigzag_threshold=-1.0 is invalid"),
    (["eval", "episodes=0"], "episodes=0 is invalid: allowed >= 1"),
    (["eval", "supervisor.zones.0.controller=magic"], "controller='magic' is invalid"),
    (["eval", "supervisor.zones.0.bearing=[10,5]"], "supervisor.zones[0].bearing=[10.0, 5.0]"),
    (["eval", "controllers=[grid]", "grid=/no/grid.pt"], "/no/grid.pt: no such file"),
    (["train", "collector.workers=0"], "collector.workers=0 is invalid"),
    (["train", "collector.num_envs=0"], "collector.num_envs=0 is invalid"),
    (["train", "algo.gamma=1"], "algo.gamma=1.0 is invalid: allowed in (0, 1)"),
    (["train", "model.hidden=[]"], "model.hidden=[] is invalid: allowed at least one layer"),
    (["train", "model.activation=sigmoid"], "model.activation='sigmoid' is invalid"),
    (["train", "logger.backend=paper"], "logger.backend='paper' is invalid"),
    (["train", "checkpoint_interval=0"], "checkpoint_interval=0 is invalid"),
    (["train", "eval.batch_size=0"], "eval.batch_size=0 is invalid"),
    (["train", "variant.heading_only=true"], "only with variant.safeguards=true"),
    (["train", "algo=ppo", "algo.clip_epsilon=2"], "algo.clip_epsilon=2.0 is invalid"),
    (["train", "train_scenario=nowhere"], "train_scenario='nowhere' is invalid"),
    (["train", "eval.scenarios=[nowhere]"], "eval.scenarios='nowhere' is invalid"),
    (["train", "env.v_max=nan"], "env.v_max=nan is invalid: allowed a finite number"),
    (["train", "+algo.lr=1"], "algo.lr=1 is invalid: allowed a key of"),
    (["train", "experiment=sac_heading"], "experiment='sac_heading' is invalid: allowed one of"),
    (["train", "experiment=null"], "experiment=None is invalid: allowed one of"),
    (["train", "-m", "experiment=sac_full_action,typo"], "experiment='typo' is invalid"),
    (["train", "hparams_search=grid"], "hparams_search='grid' is invalid"),
    (["train", "experiment=typo", "--help"], "experiment='typo' is invalid"),
    (["analyze", "controller=proportional", "slices=[200]"], "slices=200.0 is invalid"),
    (["analyze", "controller=proportional", "checks.jump_speed_fraction=2"], "jump_speed"),
    (["analyze", "controller=proportional", f"policy={POLICY}"], "exactly one of"),
    (["analyze", "policy=/no/such.pt"], "/no/such.pt: no such file"),
    (["discretize", f"policy={POLICY}", "grid.dx=0"], "grid.dx=0.0 is invalid: allowed a number"),
    (["export-c"], "grid=None is invalid: allowed a grid file"),
    (["export-c", "grid=/no/grid.pt"], "/no/grid.pt: no such file"),
    (["reproduce", "episodes=0"], "episodes=0 is invalid"),
]


@pytest.mark.parametrize(("argv", "message"), CASES, ids=[" ".join(a) for a, _ in CASES])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys, argv, message):
    run_dir = tmp_path / "run"
    with pytest.raises(SystemExit) as exit_:
        main([*argv, f"hydra.run.dir={run_dir}"])
    err = capsys.readouterr().err.strip()
    assert exit_.value.code == 2 and message in err, err
    assert "\n" not in err and "Traceback" not in err
    assert not run_dir.exists()


@contextlib.contextmanager
def held_by_another_process(run_dir):
    """Another process holds the run directory's lock, as a running rlctl would."""
    run_dir.mkdir(parents=True, exist_ok=True)
    code = (
        "import fcntl, sys, time; f = open(sys.argv[1], 'a'); fcntl.flock(f, fcntl.LOCK_EX); "
        "print('held', flush=True); time.sleep(120)"
    )
    holder = subprocess.Popen(
        [sys.executable, "-c", code, str(run_dir / ".rlctl-lock")],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        yield
    finally:
        holder.kill()
        holder.wait()


@pytest.mark.skipif(importlib.util.find_spec("mlflow") is not None, reason="mlflow installed")
def test_a_logger_whose_package_is_missing_is_one_line(tmp_path, capsys):
    run_dir = tmp_path / "run"
    with pytest.raises(SystemExit) as exit_:
        main(["train", "logger=mlflow", f"hydra.run.dir={run_dir}"])
    err = capsys.readouterr().err.strip()
    assert exit_.value.code == 2 and "\n" not in err and not run_dir.exists()
    assert "logger.backend='mlflow' is invalid: allowed 'mlflow' once mlflow is installed" in err


def test_a_run_directory_that_cannot_be_written_is_one_line(tmp_path, capsys):
    (tmp_path / "a_file").write_text("in the way")
    run_dir = tmp_path / "a_file" / "run"
    with pytest.raises(SystemExit) as exit_:
        main(["eval", "episodes=1", f"hydra.run.dir={run_dir}"])
    err = capsys.readouterr().err.strip()
    assert exit_.value.code == 2 and "\n" not in err
    assert "allowed a directory rlctl can create and write into (Not a directory)" in err


def test_a_run_directory_belongs_to_one_run(tmp_path, capsys):
    run_dir = tmp_path / "busy"
    with held_by_another_process(run_dir), pytest.raises(SystemExit) as exit_:
        main(["eval", "episodes=1", "scenarios=[catch_up]", f"hydra.run.dir={run_dir}"])
    assert exit_.value.code == 2
    assert "another rlctl run holds it" in capsys.readouterr().err
    assert [p.name for p in run_dir.iterdir()] == [".rlctl-lock"]


def test_a_damaged_latest_checkpoint_falls_back_to_the_previous_one(tmp_path, capsys):
    for frames in (256, 512):
        save_checkpoint(tmp_path, frames, {"config": "x", "frames": frames}, lambda p: None)
    newest = tmp_path / "checkpoints" / f"{512:012d}" / "state.pt"
    newest.write_bytes(newest.read_bytes()[:100])  # truncated by a crash
    found = latest_checkpoint(tmp_path)
    assert found.name == f"{256:012d}" and "damaged" in capsys.readouterr().err
    assert torch.load(found / "state.pt", weights_only=True)["frames"] == 256


def test_a_resume_puts_back_the_best_policy_of_its_checkpoint(tmp_path):
    """A best_policy.pt written after the last checkpoint belongs to frames the resume
    re-runs: it goes back to the checkpoint's (or away, if the checkpoint had none)."""
    save_checkpoint(tmp_path, 256, {"config": "x"}, lambda p: None)
    (tmp_path / "best_policy.pt").write_bytes(b"best at 300 frames")
    ckpt = save_checkpoint(tmp_path, 512, {"config": "x"}, lambda p: None)
    (tmp_path / "best_policy.pt").write_bytes(b"best at 600 frames, after the checkpoint")
    restore_best_policy(ckpt, tmp_path)
    assert (tmp_path / "best_policy.pt").read_bytes() == b"best at 300 frames"
    restore_best_policy(tmp_path / "checkpoints" / f"{256:012d}", tmp_path)
    assert not (tmp_path / "best_policy.pt").exists()


def test_an_error_found_inside_a_command_is_one_line_too(tmp_path, capsys, monkeypatch):
    """Past the pre-flight (bypassed here), the app itself reports a user error: exit 2."""
    monkeypatch.setattr("rlctl.cli.preflight", lambda command, rest: rest)
    with pytest.raises(SystemExit) as exit_:
        main(["eval", "env.v_min=300", f"hydra.run.dir={tmp_path / 'run'}"])
    err = capsys.readouterr().err.strip()
    assert exit_.value.code == 2 and "env.v_min=300.0 is invalid" in err
    assert "Traceback" not in err and "\n" not in err


@pytest.mark.parametrize(
    ("overrides", "run_dir"),
    [
        (["resume=/r/a"], "/r/a"),
        (["resume='/r/b'"], "/r/b"),
        (["resume=null"], None),
        (["resume=Null"], None),
        (["resume=/r/c", "~resume"], None),
    ],
)
def test_resume_runs_in_the_resumed_directory_as_hydra_parses_it(overrides, run_dir):
    got = _value(_resume_overrides(overrides), "hydra.run.dir")
    assert got == run_dir


def test_a_resume_of_a_running_run_is_refused(tmp_path):
    running = tmp_path / "running"
    with held_by_another_process(running), pytest.raises(ConfigError, match="holds it"):
        lock_run_dir(_resume_overrides([f"resume={running}"]))
    lock_dir(running)  # free again once the other run has ended


def test_a_fresh_training_into_a_run_directory_is_refused(tmp_path, capsys):
    (tmp_path / "run" / "checkpoints").mkdir(parents=True)
    (tmp_path / "run" / "checkpoints" / "latest").write_text("000000000256\n")
    with pytest.raises(SystemExit) as exit_:
        main(["train", f"hydra.run.dir={tmp_path / 'run'}"])
    assert exit_.value.code == 2 and "resume=" in capsys.readouterr().err
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == ["checkpoints"]


def test_a_bad_job_in_a_multirun_is_recorded_and_the_others_run(tmp_path):
    """A user error in one job of an eval sweep: that job's FAILED, the next job runs."""
    sweep = tmp_path / "s"
    run = subprocess.run(
        [RLCTL, "eval", "-m", "scenario.catch_up.max_steps=0,10", "scenarios=[catch_up]"]
        + ["controllers=[proportional]", "episodes=2", "record.episodes=0", "progress=false"]
        + [f"hydra.sweep.dir={sweep}"],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr
    assert "max_steps=0 is invalid" in (sweep / "0" / "FAILED").read_text()
    assert (sweep / "1" / "metrics.csv").exists()
    assert "1 of 2 jobs not ok" in (sweep / "sweep.md").read_text()


def test_an_optional_group_takes_every_existing_option_and_glob_sweeps():
    for overrides in (
        ["experiment=sac_full_action"],
        ["-m", "experiment=glob(sac_*)"],
        ["-m", "experiment=sac_full_action,ppo_full_action"],
        ["~experiment"],
    ):
        check_optional_groups("train", overrides)  # no ConfigError
    with pytest.raises(ConfigError, match="experiment='nope' is invalid"):
        check_optional_groups("train", ["experiment=nope"])


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("  roll_rate: 60.0\n", "the policy's env.roll_rate=60.0 is invalid: allowed null"),
        ("  action_delay: 2\n", "the policy's env.action_delay=2 is invalid: allowed 0"),
    ],
)
def test_certify_refuses_a_policy_trained_with_roll_dynamics_or_a_delay(
    tmp_path, capsys, line, message
):
    """Its reachability flies the point model, each command in its own step, so its
    proofs would not be about that drone."""
    payload = read_policy(POLICY)
    config = payload["config"].replace("  substeps: 5\n", "  substeps: 5\n" + line)
    assert config != payload["config"]
    payload["config"] = config
    write_payload(tmp_path / "trained.pt", payload)
    run_dir = tmp_path / "run"
    with pytest.raises(SystemExit) as exit_:
        main(["certify", f"policy={tmp_path / 'trained.pt'}", f"hydra.run.dir={run_dir}"])
    err = capsys.readouterr().err.strip()
    assert exit_.value.code == 2 and message in err, err
    assert "\n" not in err and not run_dir.exists()
