"""The episodes in flight between two collected batches, as plain tensors.

TorchRL checkpoints a collector's counters and its env's transforms, not the running
episodes ("runtime environment state is not generally serializable"). Ours is: the base
env's physics state, swarm plans and episode stream, plus the collector's carrier (the
observation the next step starts from, with ``episode_reward``). Saving both between
batches and putting them back after the resumed collector is built makes a resumed run
step on exactly as the uninterrupted one does.

Only the in-process ``Collector`` is covered: with ``collector.workers > 1`` the envs live
in worker processes, ``capture`` returns None and a resume starts new episodes.
"""

from __future__ import annotations

from tensordict import TensorDict
from torchrl.collectors import Collector


def capture(collector) -> dict | None:
    """{"env": ..., "carrier": ...} of an in-process collector, else None."""
    if not isinstance(collector, Collector):
        return None
    return {
        "env": collector.env.base_env.runtime_state(),
        "carrier": collector._carrier.to_dict(),  # no public accessor in torchrl 0.14
    }


def restore(collector, saved: dict) -> bool:
    """Put ``saved`` back into a freshly built collector; False if it cannot hold it."""
    if not isinstance(collector, Collector):
        return False
    carrier = collector._carrier
    restored = TensorDict(saved["carrier"], batch_size=carrier.batch_size)
    if not set(carrier.keys(True, True)) <= set(restored.keys(True, True)):
        return False  # a fresh carrier holds the reset keys; a saved one adds the policy's
    collector.env.base_env.load_runtime_state(saved["env"])
    carrier.update(restored)
    return True
