"""The episodes in flight between two collected batches, as plain tensors.

TorchRL checkpoints a collector's counters and its env's transforms, not the running
episodes ("runtime environment state is not generally serializable"). Ours is: the base
env's physics state, swarm plans and episode stream, plus the collector's carrier (the
observation the next step starts from, with ``episode_reward``). Saving both between
batches and putting them back after the resumed collector is built makes a resumed run
step on exactly as the uninterrupted one does.

With ``collector.workers > 1`` (processes or Ray actors) each worker's collector holds its
own env and carrier, and its own torch RNG (its exploration noise): they are read and put
back through TorchRL's ``map_fn`` / ``get_distant_attr``, which run on each worker's
collector between two batches (a sync collector's workers wait for "continue" then).
"""

from __future__ import annotations

from tensordict import TensorDict
from torchrl.collectors import Collector

ENV = "env.base_env"
"""The base env seen from a collector (under its TransformedEnv)."""


def in_process(collector) -> bool:
    """The collector steps the env in this process (not workers, not Ray actors)."""
    return isinstance(collector, Collector)


def capture(collector) -> dict:
    """What ``restore`` needs: {"env", "carrier"} in process, {"workers": [...]} else."""
    if not in_process(collector):
        states = collector.map_fn(f"{ENV}.runtime_state")
        rngs = collector.map_fn(f"{ENV}.process_rng_state")
        carriers = collector.get_distant_attr("_carrier")
        workers = [
            {"env": s, "torch_rng": r, "carrier": c.cpu().clone().to_dict()}  # not shared
            for s, r, c in zip(states, rngs, carriers, strict=True)
        ]
        saved = {"workers": workers}
        if hasattr(collector, "_traj_pool"):  # the process workers share one id counter
            saved["traj_pool"] = collector._traj_pool.state_dict()
        return saved
    saved = {
        "env": collector.env.base_env.runtime_state(),
        "carrier": collector._carrier.cpu().to_dict(),  # no public accessor in torchrl 0.14
    }
    if collector.track_traj_ids:  # the next trajectory id, so ids are not handed out twice
        saved["traj_pool"] = collector._traj_pool.state_dict()
    return saved


def _carrier_fits(carrier, saved: dict) -> TensorDict | None:
    """``saved`` as the carrier's TensorDict, or None if it cannot replace ``carrier``."""
    restored = TensorDict(saved, batch_size=carrier.batch_size)
    if not set(carrier.keys(True, True)) <= set(restored.keys(True, True)):
        return None  # a fresh carrier holds the reset keys; a saved one adds the policy's
    return restored


def restore(collector, saved: dict) -> bool:
    """Put ``saved`` back into a freshly built collector; False if it cannot hold it
    (another collector layout, worker count or batch)."""
    if not in_process(collector):
        return _restore_workers(collector, saved)
    if "carrier" not in saved:
        return False
    carrier = collector._carrier
    restored = _carrier_fits(carrier, saved["carrier"])
    if restored is None:
        return False
    collector.env.base_env.load_runtime_state(saved["env"])
    carrier.update(restored.to(collector.env.device))  # saved on the CPU
    if "traj_pool" in saved and collector.track_traj_ids:
        collector._traj_pool.load_state_dict(saved["traj_pool"])
    return True


def _restore_workers(collector, saved: dict) -> bool:
    workers = saved.get("workers")
    carriers = collector.get_distant_attr("_carrier")
    if workers is None or len(workers) != len(carriers):
        return False
    restored = [_carrier_fits(c, w["carrier"]) for c, w in zip(carriers, workers, strict=True)]
    if any(r is None for r in restored):
        return False
    collector.map_fn(f"{ENV}.load_runtime_state", [(w["env"],) for w in workers])
    collector.map_fn(f"{ENV}.load_process_rng_state", [(w["torch_rng"],) for w in workers])
    collector.map_fn("_carrier.update", [(r,) for r in restored])
    if "traj_pool" in saved and hasattr(collector, "_traj_pool"):
        collector._traj_pool.load_state_dict(saved["traj_pool"])
    return True
