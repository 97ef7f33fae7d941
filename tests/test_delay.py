"""Actuation delay (``env.action_delay``): each command is flown k control steps late, the
spawn's flight held until the first lands, and the queue is state (resets, resume)."""

import pytest
import torch
from tensordict import TensorDict

from rlctl.envs.formation import DroneFormationEnv

from .conftest import eval_config

CFG = eval_config()


def _base(delay: int, n: int = 8) -> DroneFormationEnv:
    return DroneFormationEnv(
        CFG.env.limits(), CFG.scenario["catch_up"], n, 2000, seed=4, action_delay=delay
    )


def _commands(n: int, steps: int) -> list[torch.Tensor]:
    """Physical commands (relative heading within +-1.4 rad, speed in [v_min, v_max])."""
    gen = torch.Generator().manual_seed(7)
    lim = CFG.env.limits()
    return [
        torch.stack(
            (
                (torch.rand(n, generator=gen) * 2 - 1) * 1.4,
                lim.v_min + (lim.v_max - lim.v_min) * torch.rand(n, generator=gen),
            ),
            -1,
        )
        for _ in range(steps)
    ]


def _step(env, command):
    return env.step(TensorDict({"action": command}, batch_size=env.batch_size))["next"]


def test_a_delayed_command_is_flown_k_steps_late_after_the_spawns_flight():
    k, n = 3, 8
    delayed, prompt = _base(k, n), _base(0, n)
    start = prompt.reset()
    delayed.reset()
    hold = torch.stack((start["rel_heading"], start["speed"]), -1)
    commands = _commands(n, 12)
    flown = [hold] * k + commands
    for command, late in zip(commands, flown, strict=False):
        a, b = _step(delayed, command), _step(prompt, late)
        for key in ("drone_pos", "drone_heading", "speed", "rel_pos"):
            assert torch.equal(a[key], b[key]), key


def test_the_queue_refills_on_a_partial_reset_and_resumes_bit_for_bit():
    env, n = _base(2), 8
    env.reset()
    for command in _commands(n, 3):
        _step(env, command)
    before = env.runtime_state()["state"]
    mask = torch.zeros(n, 1, dtype=torch.bool)
    mask[5] = True
    fresh = env.reset(TensorDict({"_reset": mask}, batch_size=[n]))
    queued = env.runtime_state()["state"]
    for key, spawn in (("queued_heading", "rel_heading"), ("queued_speed", "speed")):
        assert torch.equal(queued[key][:, 5], fresh[spawn][5].expand(2))  # the new spawn's
        others = torch.arange(n) != 5
        assert torch.equal(queued[key][:, others], before[key][:, others])  # the others stay
    saved, later = env.runtime_state(), _commands(n, 4)
    first = [_step(env, c)["drone_pos"] for c in later]
    other = _base(2)
    other.reset()
    other.load_runtime_state(saved)
    again = [_step(other, c)["drone_pos"] for c in later]
    assert all(torch.equal(a, b) for a, b in zip(first, again, strict=True))
    shorter = _base(1)
    shorter.reset()  # the same keys, a queue of another length: another env's state
    with pytest.raises(ValueError, match="action_delay"):
        shorter.load_runtime_state(saved)
