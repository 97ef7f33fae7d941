"""Batched evaluation: every controller meets the same initial conditions on every scenario."""

from __future__ import annotations

import zlib
from collections.abc import Callable
from dataclasses import replace

import torch

from rlctl.controllers.safeguards import SAFEGUARD_FLAGS
from rlctl.envs.build import make_env
from rlctl.evaluate.batch import EpisodeBatch
from rlctl.evaluate.metrics import METRIC_COLUMNS, Attribution, EpisodeTracker
from rlctl.evaluate.reference import best_of
from rlctl.output.progress import progress
from rlctl.policies.registry import (
    REFERENCE,
    ControllerContext,
    Controllers,
    check_reference_members,
)
from rlctl.schema.device import resolve_device
from rlctl.schema.env import validate_scenarios
from rlctl.schema.eval import EvalConfig

TRACE_KEYS = [
    "drone_pos",
    "set_pos",
    "swarm_pos",
    "drone_heading",
    "rel_heading",
    "speed",
    "distance",
    "violation",
    "accel",
    "turn_rate",
]

PolicyFactory = Callable[[str, int], torch.nn.Module]
"""``(scenario name, batch seed) -> policy``."""


def stable_seed(*parts) -> int:
    """A seed derived from names and numbers, identical across runs and machines."""
    return zlib.crc32("/".join(map(str, parts)).encode()) % (2**31)


@torch.no_grad()
def run_episodes(
    env,
    policy,
    *,
    zigzag_threshold: float,
    record: int | torch.Tensor = 0,
    zone_is_rl=None,
    time_bound=None,
) -> EpisodeBatch:
    """Run every episode of the batched ``env`` to its end (no auto-reset).

    ``zone_is_rl``: for the supervisor, which zones hand the step to DISCRETE RL.
    ``time_bound``: the episodes' lower bounds on the time to join, if already known (they
    depend on the episodes only, not on the controller); computed otherwise.
    The traces of the first ``record`` episodes (or of the batch positions ``record``
    lists) hold row t = the state at step t and what the policy wrote there (safeguard
    flags, zone), plus ``zigzag``: a zigzag ends at row t.
    """
    td = env.reset()
    base = env.base_env
    time_bound = base.join_time_bound() if time_bound is None else time_bound
    tracker = EpisodeTracker(td, base.limits.dt, zigzag_threshold)
    n, dev = td.batch_size[0], td.device
    attribution = Attribution(n, zone_is_rl, dev)
    idx = torch.arange(min(record, n), device=dev) if isinstance(record, int) else record.to(dev)
    record = len(idx)
    frames, zigzags = [], [torch.zeros(record, dtype=torch.bool, device=dev)]
    keys = TRACE_KEYS + SAFEGUARD_FLAGS + ["zone"]
    for _ in range(base.max_steps):
        td = policy(td)
        if record:
            frames.append({k: td[k][idx].clone() for k in keys if k in td})
        attribution.update(tracker.active, td)
        td = env.step(td)
        zigzags.append(tracker.update(td["next"], td.get("grid_clamped", None))[idx])
        if tracker.all_done:
            break
        td = td["next"]
    traces = {}
    if record:
        last = {k: td["next"][k][idx] for k in TRACE_KEYS}
        frames.append({**frames[-1], **last})
        traces = {k: torch.stack([f[k] for f in frames]) for k in frames[0]}
        traces["zigzag"] = torch.stack(zigzags)
    lengths = tracker.steps[idx].clone()
    metrics = {**tracker.results(), **attribution.results(tracker.steps)}
    metrics.update(
        start_distance=tracker.d0.double(),
        time_bound=time_bound.double(),
        turns_seen=base.turns_seen(tracker.steps),
    )
    # the tables and recordings read these element by element: one copy to the host
    on_cpu = {k: v.cpu() for k, v in metrics.items()}
    return EpisodeBatch(on_cpu, {k: v.cpu() for k, v in traces.items()}, lengths.cpu())


def open_controllers(cfg: EvalConfig, names: list[str]) -> Controllers:
    """The registry's controllers, their files opened; the scenarios checked against the
    cone margin each policy or grid file flies with."""
    controllers = Controllers(ControllerContext.from_eval(cfg), names)
    for control in controllers.file_controls():
        validate_scenarios(cfg.scenario, cfg.scenarios, cfg.env, control)
    return controllers


def evaluate(
    cfg: EvalConfig, overrides: dict[str, PolicyFactory] | None = None
) -> tuple[list[dict], dict[tuple[str, str], EpisodeBatch]]:
    """All ``cfg.scenarios`` x ``cfg.controllers``: metric rows and recorded episodes.

    Controllers come from the registry; ``overrides`` maps a name to a factory
    ``(scenario name, seed) -> policy`` instead (the trainer's live actor as ``rl``).
    """
    overrides = overrides or {}
    registry_names = [c for c in cfg.controllers if c not in overrides]
    if REFERENCE in registry_names:
        check_reference_members(cfg.reference_members)
        registry_names += cfg.reference_members
    fly = _Flights(cfg, open_controllers(cfg, registry_names), overrides)
    rows: list[dict] = []
    recorded: dict[tuple[str, str], EpisodeBatch] = {}
    pairs = [(s, c) for s in cfg.scenarios for c in cfg.controllers]
    bar = progress(pairs, desc="eval", unit="run", disable=not cfg.progress)
    first = cfg.record.select == "first"
    for scenario_name, controller in bar:
        bar.set_postfix_str(f"{scenario_name} / {controller}")
        mine = []
        for start in range(0, cfg.episodes, cfg.batch_size):
            episodes = torch.arange(start, min(start + cfg.batch_size, cfg.episodes))
            record = cfg.record.episodes if start == 0 and first else 0
            batch = fly(scenario_name, controller, episodes, record)
            if record:
                recorded[(scenario_name, controller)] = batch
            for i, episode in enumerate(episodes.tolist()):
                row = {"scenario": scenario_name, "controller": controller}
                row["flown_by"] = batch.flown_by[i] if batch.flown_by else controller
                row.update(episode=episode, seed=cfg.seed)
                row.update({k: batch.metrics[k][i].item() for k in METRIC_COLUMNS})
                mine.append(row)
        rows += mine
        if not first and cfg.record.episodes > 0:  # fly their batches again, recorded
            chosen = select_episodes(mine, cfg.record.select, cfg.record.episodes)
            recorded[(scenario_name, controller)] = _replay(
                fly, cfg, scenario_name, controller, chosen
            )
    return rows, recorded


def _replay(fly, cfg: EvalConfig, scenario_name: str, controller: str, chosen: list[int]):
    """The ``chosen`` episodes, traced: each batch that held one is flown again exactly as
    before (same episodes, same batch: CPU kernels round differently at other batch sizes),
    and the traces of the chosen columns are joined, padded to the longest."""
    parts = []
    for start in sorted({e // cfg.batch_size * cfg.batch_size for e in chosen}):
        episodes = torch.arange(start, min(start + cfg.batch_size, cfg.episodes))
        mine = torch.tensor([e - start for e in chosen if start <= e < start + cfg.batch_size])
        batch = fly(scenario_name, controller, episodes, mine)
        batch.metrics = {k: v[mine] for k, v in batch.metrics.items()}
        if batch.flown_by is not None:
            batch.flown_by = [batch.flown_by[i] for i in mine.tolist()]
        batch.episodes = episodes[mine]
        parts.append(batch)
    steps = max(p.traces["zigzag"].shape[0] for p in parts)

    def padded(t: torch.Tensor) -> torch.Tensor:  # repeat the last row (past each length)
        return torch.cat((t, t[-1:].expand(steps - t.shape[0], *t.shape[1:])))

    return EpisodeBatch(
        metrics={k: torch.cat([p.metrics[k] for p in parts]) for k in parts[0].metrics},
        traces={k: torch.cat([padded(p.traces[k]) for p in parts], 1) for k in parts[0].traces},
        lengths=torch.cat([p.lengths for p in parts]),
        episodes=torch.cat([p.episodes for p in parts]),
        flown_by=None if parts[0].flown_by is None else sum((p.flown_by for p in parts), []),
    )


class _Flights:
    """Flies a batch of chosen episodes of (scenario, controller), remembering each
    batch's lower bounds on the time to join (they depend on the episodes only) and each
    flight (deterministic: a reference member also evaluated on its own flies once)."""

    def __init__(self, cfg: EvalConfig, controllers: Controllers, overrides: dict):
        self.cfg, self.controllers, self.overrides = cfg, controllers, overrides
        self.zone_is_rl = torch.tensor([z.controller == "rl" for z in cfg.supervisor.zones])
        self.bounds: dict[tuple, torch.Tensor] = {}
        self.flown: dict[tuple, EpisodeBatch] = {}
        self.device = resolve_device(cfg.device)

    def __call__(self, scenario_name: str, controller: str, episodes: torch.Tensor, record):
        traced = record if isinstance(record, int) else tuple(record.tolist())
        key = (scenario_name, controller, tuple(episodes.tolist()), traced)
        if key not in self.flown:
            self.flown[key] = self._fly(scenario_name, controller, episodes, record)
        return replace(self.flown[key])  # a copy: _replay reassigns its fields

    def _fly(self, scenario_name: str, controller: str, episodes: torch.Tensor, record):
        if controller == REFERENCE:  # every member on these episodes, the best kept
            members = self.cfg.reference_members
            flights = [self(scenario_name, m, episodes, record) for m in members]
            n = len(episodes)
            traced = torch.arange(min(record, n)) if isinstance(record, int) else record
            return best_of(flights, members, traced)
        cfg = self.cfg
        scenario = cfg.scenario[scenario_name]
        env = make_env(
            cfg.env,
            scenario,
            num_envs=len(episodes),
            seed=stable_seed(cfg.seed, scenario_name),
            device=self.device,
        )
        env.base_env.rng.start_at(episodes)
        seed = stable_seed(cfg.seed, scenario_name, controller)
        if controller in self.overrides:
            policy = self.overrides[controller](scenario_name, seed)
        else:
            policy = self.controllers.make(controller, scenario, seed).to(self.device)
        key = (scenario_name, *episodes.tolist())
        batch = run_episodes(
            env,
            policy,
            zigzag_threshold=cfg.zigzag_threshold,
            record=record,
            zone_is_rl=self.zone_is_rl if controller == "supervised" else None,
            time_bound=self.bounds.get(key),
        )
        self.bounds[key] = batch.metrics["time_bound"]
        return batch


MAX_VIOLATING_RECORDED = 100
"""``record.select=violating`` draws at most this many violating episodes per run pair."""


def select_episodes(rows: list[dict], select: str, k: int) -> list[int]:
    """Episode indices to record among ``rows`` (one scenario x controller): see
    ``RecordSpec.select``. Worst = not joined first, then the slowest approach."""
    worst = sorted(rows, key=lambda r: (bool(r["success"]), r["approach_speed"], r["episode"]))
    chosen = []
    if select == "violating":
        chosen = [r["episode"] for r in worst if r["direction_violations"] > 0]
        chosen = chosen[:MAX_VIOLATING_RECORDED]
    for r in worst:
        if len(chosen) >= k:
            break
        if r["episode"] not in chosen:
            chosen.append(r["episode"])
    return chosen
