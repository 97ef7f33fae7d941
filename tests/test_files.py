"""Every file the tool reads back is plain data: a crafted pickle runs nothing."""

import os

import pytest
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict

from rlctl.analysis.discrete import discretize
from rlctl.policies.files import (
    BUFFER_FORMAT,
    CHECKPOINT_FORMAT,
    GRID_FORMAT,
    POLICY_FORMAT,
    ArtifactError,
    read_payload,
    read_policy,
    write_payload,
)
from rlctl.policies.learned import load_actor, load_grid
from rlctl.policies.networks import make_actor
from rlctl.policies.registry import check_controller_names
from rlctl.schema.checks import ConfigError
from rlctl.train.builders import make_train_env
from rlctl.train.checkpoint import load_checkpoint, save_policy
from rlctl.train.sac import SacAlgorithm

from .conftest import COARSE, POLICY, train_config


class Evil:
    """Unpickling it would run a shell command that leaves a marker file."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def _plant(path, fmt, marker):
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"format": fmt, "payload": Evil(marker)}, path)


def _sac():
    cfg = train_config("replay_buffer.size=1000")
    return SacAlgorithm(cfg, make_train_env(cfg, num_envs=2), make_actor(cfg))


LOADERS = {
    "policy": (POLICY_FORMAT, "policy.pt", lambda p: load_actor(p)),
    "grid": (GRID_FORMAT, "grid.pt", lambda p: load_grid(p)),
    "checkpoint": (CHECKPOINT_FORMAT, "ckpt/state.pt", lambda p: load_checkpoint(p.parent)),
    "replay buffer": (BUFFER_FORMAT, "rb/buffer.pt", lambda p: _sac().load_buffer(p.parent)),
}


@pytest.mark.parametrize("what", list(LOADERS))
def test_a_malicious_file_runs_nothing_at_any_load_path(tmp_path, what):
    fmt, name, load = LOADERS[what]
    marker = tmp_path / "pwned"
    _plant(tmp_path / name, fmt, marker)
    with pytest.raises(ArtifactError) as err:
        load(tmp_path / name)
    assert not marker.exists(), f"{what}: code from the file ran"
    assert "refused" in str(err.value) and "weights_only=False" not in str(err.value)


def test_the_replay_buffer_round_trips_as_plain_tensors(tmp_path):
    algo = _sac()
    n = 40
    data = TensorDict(
        {
            "observation": torch.randn(n, 5),
            "action": torch.rand(n, 2),
            ("next", "observation"): torch.randn(n, 5),
            ("next", "reward"): torch.randn(n, 1),
            ("next", "done"): torch.zeros(n, 1, dtype=torch.bool),
            ("next", "terminated"): torch.zeros(n, 1, dtype=torch.bool),
        },
        batch_size=[n],
    )
    algo.store(data)
    algo.dump_buffer(tmp_path / "rb")
    assert read_payload(tmp_path / "rb" / "buffer.pt", BUFFER_FORMAT)["format"] == BUFFER_FORMAT
    other = _sac()
    other.load_buffer(tmp_path / "rb")
    assert len(other.buffer) == n
    torch.manual_seed(3)
    a = algo.buffer.sample()
    torch.manual_seed(3)
    b = other.buffer.sample()
    assert torch.equal(a["observation"], b["observation"])


def test_bad_policy_files_fail_clearly(tmp_path):
    with pytest.raises(ArtifactError, match="no such file"):
        read_policy(tmp_path / "missing.pt")
    truncated = tmp_path / "policy.pt"
    truncated.write_bytes(b"PK\x03\x04 not really a zip")
    with pytest.raises(ArtifactError, match="unreadable"):
        read_policy(truncated)
    torch.save({"format": "something-else"}, tmp_path / "other.pt")
    with pytest.raises(ArtifactError, match="expected 'rlctl-policy-1'"):
        read_policy(tmp_path / "other.pt")
    empty = tmp_path / "empty_run"
    empty.mkdir()
    with pytest.raises(ArtifactError, match="without best_policy.pt"):
        read_policy(empty)


def test_a_file_from_before_the_schema_cleanup_loads_and_a_contradictory_one_is_refused(tmp_path):
    payload = read_policy(POLICY)
    legacy = OmegaConf.to_container(OmegaConf.create(payload["config"]))
    # as files were written before the cleanup: the cone margin also under safeguards, the
    # eval batch under env, PPO's fields under algo, no safeguards.gain (it was control.gain)
    legacy["safeguards"]["margin"] = legacy["control"]["cone_margin"]
    legacy["env"]["num_envs"] = 64
    legacy["algo"]["ppo_epochs"] = 10
    del legacy["safeguards"]["gain"]
    legacy["control"]["gain"] = 0.02
    old = tmp_path / "old.pt"  # unstamped, as files were then
    torch.save({**payload, "config": OmegaConf.to_yaml(OmegaConf.create(legacy))}, old)
    _, cfg = load_actor(old)
    assert cfg.control.cone_margin == legacy["safeguards"]["margin"]
    assert cfg.safeguards.gain == 0.02  # the safeguards it was trained with
    assert type(cfg.algo).__name__ == "SacSpec" and not hasattr(cfg.algo, "ppo_epochs")
    legacy["safeguards"]["margin"] = 25.0
    bad = tmp_path / "bad.pt"
    write_payload(bad, {**payload, "config": OmegaConf.to_yaml(OmegaConf.create(legacy))})
    with pytest.raises(ArtifactError, match=r"bad\.pt: trained with safeguards\.margin=25"):
        load_actor(bad)


def test_every_controller_name_is_checked_before_any_file():
    with pytest.raises(ConfigError, match="controllers='bogus'"):
        check_controller_names(["rl", "grid", "bogus"], None, None)
    with pytest.raises(ConfigError, match="policy=None"):
        check_controller_names(["proportional", "rl"], None, None)


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (lambda a: a.fill_(float("nan")), "not all finite"),
        (lambda a: a.mul_(50.0), "allowed the normalized action box"),
    ],
)
def test_a_damaged_grid_is_refused_on_load(tmp_path, damage, message):
    payload = discretize(POLICY, COARSE)
    damage(payload["actions"])
    write_payload(tmp_path / "grid.pt", payload)
    with pytest.raises(ArtifactError, match=message):
        load_grid(tmp_path / "grid.pt")


def test_a_saved_policy_and_grid_say_where_they_came_from(tmp_path):
    save_policy(tmp_path / "p.pt", actor_state={}, config_yaml="x: 1", info={})
    grid = discretize(POLICY, COARSE)
    for payload in (read_payload(tmp_path / "p.pt", POLICY_FORMAT), grid):
        made_by = payload["provenance"]
        assert set(made_by) >= {"git_commit", "git_dirty", "packages", "host"}
        assert made_by["packages"]["torch"].startswith("2.13")


def test_a_policy_with_non_finite_weights_is_refused(tmp_path):
    payload = read_policy(POLICY)
    first = next(iter(payload["actor"]))
    payload["actor"][first] = torch.full_like(payload["actor"][first], float("inf"))
    write_payload(tmp_path / "p.pt", payload)
    with pytest.raises(ArtifactError, match="not all finite"):
        load_actor(tmp_path / "p.pt")


def test_flipped_bytes_are_refused_and_a_missing_hash_is_named(tmp_path, capsys):
    """torch does not check its zip CRCs: the content hash catches what it lets through."""
    payload = read_policy(POLICY)
    weight = next(t for t in payload["actor"].values() if t.numel() >= 64)
    good = tmp_path / "good.pt"
    write_payload(good, payload)
    assert read_policy(good)["actor"].keys() == payload["actor"].keys()
    raw = bytearray(good.read_bytes())
    at = bytes(raw).find(weight.contiguous().numpy().tobytes())
    assert at > 0
    raw[at + 17] ^= 0xFF
    flipped = tmp_path / "flipped.pt"
    flipped.write_bytes(bytes(raw))
    with pytest.raises(ArtifactError, match="does not match its SHA-256"):
        read_policy(flipped)
    torch.save(payload, tmp_path / "unhashed.pt")  # a file from before the stamping
    assert read_policy(tmp_path / "unhashed.pt")["actor"].keys() == payload["actor"].keys()
    assert "no content hash" in capsys.readouterr().err
