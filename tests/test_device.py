"""The ``device`` key: refused where this machine lacks the device, and every tensor the
simulator, the controllers, the evaluation and the updates create placed on purpose.

Without a GPU the placement is checked with PyTorch's ``meta`` device: with it as the
default device, a tensor created without ``device=`` is a meta tensor, and meeting the
run's CPU tensors fails at once: the very mistake that breaks a run on CUDA. The
CUDA tests run where torch sees a GPU (``experiments/benchmark_gpu.py`` prepares the rest).
"""

import contextlib
import warnings

import pytest
import torch

from rlctl.analysis.discrete import discretize
from rlctl.envs.build import make_env
from rlctl.envs.formation import DroneFormationEnv
from rlctl.evaluate.flight import run_episodes
from rlctl.evaluate.runner import evaluate, open_controllers
from rlctl.policies.files import write_payload
from rlctl.policies.networks import make_actor
from rlctl.schema.checks import ConfigError
from rlctl.schema.device import resolve_device, validate_device
from rlctl.train import in_flight
from rlctl.train.algorithm import make_algorithm
from rlctl.train.builders import make_collector, make_train_env

from .conftest import COARSE, POLICY, TINY_TRAIN, eval_config, train_config

CUDA = torch.cuda.is_available()
CONTROLLERS = [
    "proportional",
    "pursuit",
    "random+safeguards",
    "rl",
    "optimal",
    "intercept",
    "grid",
    "supervised",
]


@contextlib.contextmanager
def unplaced_tensors_fail():
    """A tensor made without ``device=`` lands on ``meta`` and cannot meet a CPU one."""
    torch.set_default_device("meta")
    try:
        yield
    finally:
        torch.set_default_device(None)


def test_device_names_are_checked():
    for bad in ("gpu", "cuda:x", "tpu", ""):
        with pytest.raises(ConfigError, match=r"device='.*' is invalid: allowed cpu, cuda"):
            validate_device(bad)
    with pytest.raises(
        ConfigError, match=r"device='cuda:99' is invalid: allowed .*cpu or auto \(torch sees"
    ):
        validate_device("cuda:99")
    assert resolve_device("auto").type == ("cuda" if CUDA else "cpu")
    assert resolve_device("cpu") == torch.device("cpu")


@pytest.mark.skipif(CUDA, reason="this machine has a GPU")
def test_cuda_is_refused_without_a_gpu():
    with pytest.raises(ConfigError, match="torch sees 0 CUDA device"):
        validate_device("cuda")


@pytest.fixture(scope="module")
def grid_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("grid") / "grid.pt"
    write_payload(path, discretize(POLICY, COARSE))
    return path


@pytest.mark.parametrize("name", CONTROLLERS)
def test_episodes_place_every_tensor(name, grid_file):
    """Reset, physics, safeguards, controller, metrics and traces: the same numbers with
    every unplaced tensor made to fail (the episodes' own batch of 6, a turning swarm)."""
    cfg = eval_config(f"policy={POLICY}", f"grid={grid_file}", "scenarios=[full_trajectory]")
    cfg.optimal.candidates, cfg.optimal.horizon = 8, 5  # placement, not quality: a cheap MPC
    controllers = open_controllers(cfg, [name])
    scenario = cfg.scenario["full_trajectory"]
    batches = []
    for guard in (contextlib.nullcontext, unplaced_tensors_fail):
        # built outside: TorchRL's and tensordict's own builders make unplaced tensors
        env = make_env(cfg.env, scenario, num_envs=6, seed=3)
        policy = controllers.make(name, scenario, 5)
        with guard():
            batches.append(run_episodes(env, policy, zigzag_threshold=5.0, record=2))
    plain, checked = batches
    for key, value in plain.metrics.items():
        assert torch.equal(value.nan_to_num(-1), checked.metrics[key].nan_to_num(-1)), key
    for key, value in plain.traces.items():
        assert torch.equal(value, checked.traces[key]), key


def test_the_simulator_is_built_with_every_tensor_placed():
    """The base env's specs, first reset and steps, built inside the guard."""
    cfg = eval_config()
    scenario = cfg.scenario["full_trajectory"]
    with unplaced_tensors_fail():
        env = DroneFormationEnv(cfg.env.limits(), scenario, 4, 100, device="cpu")
        td = env.reset()
        td["action"] = env.action_spec.rand()
        out = env.step(td)["next"]
        assert env.observation_spec.device == torch.device("cpu")
    assert out["distance"].device.type == "cpu" and torch.isfinite(out["distance"]).all()


@pytest.mark.parametrize("algo", ["sac", "ppo"])
def test_losses_buffers_and_checkpoint_state_place_every_tensor(algo):
    """A collected batch into the algorithm (SAC: its replay buffer; PPO: GAE), the loss
    on a minibatch, and the episodes-in-flight capture and restore of a checkpoint. (The
    optimizer step is left out: Adam keeps its step counts on the CPU by design.)"""
    cfg = train_config(*TINY_TRAIN, f"algo={algo}", "collector.init_random_frames=0")
    env = make_train_env(cfg)
    actor = make_actor(cfg)
    with torch.no_grad():
        actor(env.reset())
    algorithm = make_algorithm(cfg, env, actor)
    collector = make_collector(cfg, env, actor, 512, 0, cfg.seed)
    data = next(iter(collector))
    with unplaced_tensors_fail():
        if algo == "sac":
            algorithm.store(data)
            batch = algorithm.buffer.sample()
        else:
            with torch.no_grad():
                algorithm.advantage(data)
            batch = data.reshape(-1)[:64]
        losses = algorithm.loss(batch)
        assert in_flight.restore(collector, in_flight.capture(collector))
    collector.shutdown()
    assert all(v.device.type == "cpu" and torch.isfinite(v).all() for v in losses.values())


@pytest.mark.skipif(not CUDA, reason="needs a CUDA device")
def test_cuda_evaluation_matches_the_cpu():
    """The same episodes on the GPU: metrics equal to float32 rounding (other kernels)."""
    base = ["episodes=64", "controllers=[proportional,rl,random+safeguards]"]
    rows = {d: evaluate(eval_config(*base, f"device={d}"))[0] for d in ("cpu", "cuda")}
    for cpu, gpu in zip(rows["cpu"], rows["cuda"], strict=True):
        assert cpu["success"] == gpu["success"]
        assert cpu["approach_speed"] == pytest.approx(gpu["approach_speed"], rel=1e-3)


@pytest.mark.skipif(not CUDA, reason="needs a CUDA device")
def test_cuda_training_runs(tmp_path):
    # only where a GPU is: the other tests need no training loop
    from rlctl.train.loop import train

    summary = train(train_config(*TINY_TRAIN, "device=cuda"), tmp_path)
    assert (tmp_path / "policy.pt").exists() and summary


@pytest.mark.parametrize("workers", [1, 2])
def test_whole_batches_are_said_once_not_warned(workers, capsys):
    """TorchRL collects whole batches and warns twice when the frame counts are not
    multiples of the batch (the shipped recipes' 300 000 and 5 000 are not): rlctl says
    what it will collect in one line instead, in process and with worker processes."""
    cfg = train_config(*TINY_TRAIN, f"collector.workers={workers}")
    env = make_train_env(cfg)
    actor = make_actor(cfg)
    with torch.no_grad():
        actor(env.reset())
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        collector = make_collector(cfg, env, actor, 1000, 300, cfg.seed)
        collector.shutdown()
    assert not [w for w in caught if "frames_per_batch" in str(w.message)], caught
    said = capsys.readouterr().out
    assert "collecting 1024 frames (1000 to go, whole batches of 256)" in said
    assert "the first 512 with random actions" in said
    make_collector(cfg, env, actor, 1024, 256, cfg.seed).shutdown()  # whole: nothing said
    assert "collecting" not in capsys.readouterr().out
