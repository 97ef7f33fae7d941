"""Counter-based randomness: uniform, independent across names, and an episode is the same
whatever batch it runs in (the determinism promise: same config and seed, same numbers)."""

import pytest
import torch

from rlctl.evaluate import runner, workers
from rlctl.evaluate.runner import evaluate
from rlctl.evaluate.workers import forked_map
from rlctl.sim.random import EpisodeStream, episode_keys, integers, mix, uniform

from .conftest import comparable_rows, eval_config


def _splitmix64_finalizer(x: int) -> int:
    """The reference: Vigna's splitmix64 output function on unsigned 64-bit integers."""
    mask = (1 << 64) - 1
    z = (x + 0x9E3779B97F4A7C15) & mask
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & mask
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & mask
    return z ^ (z >> 31)


def test_mix_is_splitmix64_bit_for_bit():
    """Every episode's start and every MPC plan derive from ``mix``: it must be the
    published function (a logical shift, unsigned wrap-around) on negative keys too."""
    values = [0, 1, -1, 2**63 - 1, -(2**63), 123456789, -987654321, 0x9E3779B97F4A7C15 - 2**64]
    values += torch.randint(
        -(2**63), 2**63 - 1, (200,), generator=torch.Generator().manual_seed(1)
    ).tolist()
    got = mix(torch.tensor(values, dtype=torch.int64)).tolist()
    want = [_splitmix64_finalizer(v % 2**64) for v in values]
    assert [g % 2**64 for g in got] == want


def test_draws_are_uniform_and_independent():
    keys = episode_keys(0, torch.arange(200_000))
    a, b = uniform(keys, "a"), uniform(keys, "b")
    assert a.min() >= 0.0 and a.max() < 1.0
    assert abs(a.mean() - 0.5) < 0.005 and abs(a.var() - 1 / 12) < 0.002
    assert abs(torch.corrcoef(torch.stack((a, b)))[0, 1]) < 0.01
    hist = torch.histc(a, bins=20, min=0, max=1) / a.numel()
    assert (hist - 0.05).abs().max() < 0.003
    counts = torch.bincount(integers(keys, "k", 2, 5) - 2, minlength=4) / keys.numel()
    assert (counts - 0.25).abs().max() < 0.005
    assert not torch.equal(uniform(episode_keys(1, torch.arange(10)), "a"), a[:10])


def test_stream_advances_only_the_reset_envs_and_restores():
    stream = EpisodeStream(4, first_episode=10)
    stream.manual_seed(3)
    episodes, _ = stream.draw(None)
    assert episodes.tolist() == [10, 11, 12, 13]
    episodes, keys = stream.draw(torch.tensor([False, True, False, False]))
    assert episodes[1] == 15 and stream.next.tolist() == [14, 19, 16, 17]
    saved = stream.get_state()
    other = EpisodeStream(4)
    other.set_state(saved)
    assert torch.equal(other.draw(None)[1], stream.draw(None)[1])


def test_episodes_do_not_depend_on_the_batch_size():
    controllers = "[proportional,random+safeguards,optimal]"
    base = ["episodes=9", "scenarios=[train,turning]", f"controllers={controllers}"]
    base += ["optimal.candidates=4", "optimal.horizon=4"]
    small, _ = evaluate(eval_config(*base, "batch_size=4"))
    whole, _ = evaluate(eval_config(*base, "batch_size=9"))
    assert [r["episode"] for r in small] == [r["episode"] for r in whole]
    assert comparable_rows(small) == comparable_rows(whole)


def test_a_controller_flown_beside_others_flies_as_alone(monkeypatch):
    """``rlctl eval`` flies a scenario's controllers side by side in one env batch, and
    scenarios in forked workers on one torch thread each: the network (its kernels round
    by batch layout), a safeguarded law and a law that ends sooner must each give the
    numbers and the recorded traces they give alone, in this process, on two threads."""
    base = ["episodes=37", "scenarios=[catch_up,turning]", "record.episodes=2"]
    together = ["pursuit", "rl", "proportional+safeguards"]
    pools = []

    def spied(function, items, n):
        pools.append(n)
        return forked_map(function, items, n)

    monkeypatch.setattr(runner, "forked_map", spied)
    shared = eval_config(*base, f"controllers=[{','.join(together)}]", "workers=2")
    rows, recorded = evaluate(shared)
    assert pools == [2] and workers.may_fork()
    threads = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        for controller in together:
            alone_rows, alone = evaluate(eval_config(*base, f"controllers=[{controller}]"))
            mine = [r for r in rows if r["controller"] == controller]
            assert comparable_rows(mine) == comparable_rows(alone_rows), controller
            for scenario in ("catch_up", "turning"):
                side, solo = recorded[(scenario, controller)], alone[(scenario, controller)]
                assert torch.equal(side.lengths, solo.lengths)
                assert set(side.traces) == set(solo.traces)
                for key, trace in solo.traces.items():
                    assert torch.equal(side.traces[key], trace), (controller, key)
    finally:
        torch.set_num_threads(threads)


def test_an_error_in_a_worker_is_raised_here_in_one_line():
    """The CLI reports an error's first line and its cause's: a worker's error must come
    back with its own message, the remote traceback as a note, not as the cause."""

    def fail(item):
        raise ValueError(f"bad item {item}")

    with pytest.raises(ValueError, match="bad item") as caught:
        list(forked_map(fail, [1, 2], 2))
    assert caught.value.__cause__ is None
    assert any("Traceback" in note for note in caught.value.__notes__)
