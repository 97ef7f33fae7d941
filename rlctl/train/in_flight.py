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


def in_process(collector) -> bool:
    """The collector steps the env in this process (not workers, not Ray actors)."""
    return isinstance(collector, Collector)


def capture(collector) -> dict | None:
    """{"env": ..., "carrier": ...} of an in-process collector, else None."""
    if not in_process(collector):
        return None
    saved = {
        "env": collector.env.base_env.runtime_state(),
        "carrier": collector._carrier.cpu().to_dict(),  # no public accessor in torchrl 0.14
    }
    if collector.track_traj_ids:  # the next trajectory id, so ids are not handed out twice
        saved["traj_pool"] = collector._traj_pool.state_dict()
    return saved


def restore(collector, saved: dict) -> bool:
    """Put ``saved`` back into a freshly built collector; False if it cannot hold it."""
    if not in_process(collector):
        return False
    carrier = collector._carrier
    restored = TensorDict(saved["carrier"], batch_size=carrier.batch_size)
    restored = restored.to(collector.env.device)  # saved on the CPU
    if not set(carrier.keys(True, True)) <= set(restored.keys(True, True)):
        return False  # a fresh carrier holds the reset keys; a saved one adds the policy's
    collector.env.base_env.load_runtime_state(saved["env"])
    carrier.update(restored)
    if "traj_pool" in saved and collector.track_traj_ids:
        collector._traj_pool.load_state_dict(saved["traj_pool"])
    return True
