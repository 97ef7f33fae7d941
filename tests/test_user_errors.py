"""Bad input to any command: one line naming key, value and what is allowed; exit status 2;
nothing written or changed. In-process through ``rlctl.cli.main``, the console script's code."""

import pytest
import torch

from rlctl.apps.preflight import lock_run_dir
from rlctl.cli import main
from rlctl.train.checkpoint import latest_checkpoint, save_checkpoint

from .conftest import POLICY

CASES = [
    (["eval", "env.v_min=300"], "env.v_min=300.0 is invalid: allowed < env.v_max"),
    (["eval", "env.v_max=inf"], "env.v_max=inf is invalid: allowed a finite number"),
    (["eval", "env.dt=nan"], "env.dt=nan is invalid"),
    (["eval", "+env.vmin=80"], "env.vmin=80 is invalid: allowed a key of"),
    (["eval", "env.warp=1"], "Key 'warp' not in 'EnvSpec'"),
    (["eval", "env.dt=fast"], "could not be converted to Float"),
    (["eval", "controllers=[magic]"], "controllers='magic' is invalid: allowed one of"),
    (["eval", "controllers=[]"], "controllers=[] is invalid: allowed a non-empty list"),
    (["eval", "controllers=[optimal+safeguards]"], "controllers='optimal+safeguards'"),
    (["eval", "controllers=[rl]"], "policy=None is invalid: allowed a policy file"),
    (["eval", "controllers=[rl]", "policy=/no/such.pt"], "/no/such.pt: no such file"),
    (["eval", "controllers=[grid]", f"grid={POLICY}"], "format 'rlctl-policy-1', expected"),
    (["eval", "scenarios=[nowhere]"], "scenarios='nowhere' is invalid"),
    (["eval", "batch_size=0"], "batch_size=0 is invalid: allowed >= 1"),
    (["eval", "control.cone_margin=90"], "control.cone_margin=90.0 is invalid: allowed in (0, 90)"),
    (["eval", "env.num_envs=64"], "env.num_envs was renamed: use batch_size"),
    (["eval", "safeguards.margin=5"], "safeguards.margin was renamed: use control.cone_margin"),
    (["eval", "supervisor.zones.0.distance=[0,1000]"], "supervisor.zones: no zone covers"),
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


def test_a_run_directory_belongs_to_one_run(tmp_path, capsys):
    run_dir = tmp_path / "busy"
    lock_run_dir([f"hydra.run.dir={run_dir}"])  # this process is the first run
    with pytest.raises(SystemExit) as exit_:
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
