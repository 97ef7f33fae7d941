"""The ``reference``: per episode, the best compliant flight any of its members achieves.

An upper reference must be at least as fast as every strategy we can think of, and no
single controller is (the sampling MPC loses to INTERCEPT when the drone is ahead, and
INTERCEPT to the MPC in tight turns). So the reference flies every member on the same
episodes (same initial state, same swarm plan: episodes are batch-independent) and keeps,
per episode, the member that joined soonest without breaking the direction constraint;
if none joined, the compliant one that ended closest in approach speed. Each kept time is
achieved by a real compliant trajectory of the simulator, so the reference is an
*achievable* time (an upper bound on the optimum); the certified lower bound
(``rlctl.sim.bounds``) brackets the optimum from below, and ``summary.md`` shows both.
``flown_by`` names the member of each episode.
"""

from __future__ import annotations

import torch

from rlctl.evaluate.batch import EpisodeBatch

NOT_JOINED = 1e12
"""Score offset of an episode that did not join (ranked by approach speed below it)."""
VIOLATING = 2e12
"""Score offset of a violating episode: never kept over a compliant one."""


def episode_scores(metrics: dict[str, torch.Tensor]) -> torch.Tensor:
    """Lower is better: time to join if joined compliantly (ties in whole steps broken by
    approach speed, which also counts the distance at the last step), else by approach
    speed."""
    joined = metrics["success"] & metrics["compliant"]
    speed = metrics["approach_speed"].double()
    time = torch.nan_to_num(metrics["time_to_join"].double(), nan=0.0)
    score = torch.where(joined, time - 1e-6 * speed, NOT_JOINED - speed)
    return torch.where(metrics["compliant"], score, score + VIOLATING)


def best_of(batches: list[EpisodeBatch], members: list[str], traced: torch.Tensor) -> EpisodeBatch:
    """One batch: each episode's metrics, and trace where ``traced`` (batch positions, as
    ``rlctl.evaluate.flight`` recorded them) holds it, from its best member; ties go to the earlier
    member. Traces are padded to the longest by repeating their last row."""
    best = torch.stack([episode_scores(b.metrics) for b in batches]).argmin(0)
    rows = torch.arange(best.shape[0])
    metrics = {
        k: torch.stack([b.metrics[k] for b in batches])[best, rows] for k in batches[0].metrics
    }
    flown_by = [members[i] for i in best.tolist()]
    first = batches[0]
    if not first.traces:
        return EpisodeBatch(metrics, {}, first.lengths, first.episodes, flown_by)
    pick, columns = best[traced], torch.arange(len(traced))
    steps = max(b.traces["zigzag"].shape[0] for b in batches)
    traces = {}
    keys = dict.fromkeys(k for b in batches for k in b.traces)  # safeguard flags: some only
    for key in keys:  # [member, T + 1, R, ...] -> the picked member's column
        padded = torch.stack([_pad(_trace(b, key), steps) for b in batches])
        traces[key] = padded[pick, :, columns].movedim(0, 1)
    lengths = torch.stack([b.lengths for b in batches])[pick, columns]
    return EpisodeBatch(metrics, traces, lengths, first.episodes, flown_by)


def _trace(batch: EpisodeBatch, key: str) -> torch.Tensor:
    """The member's trace of ``key``; all False where it has none (a safeguard flag of a
    member without safeguards)."""
    if key in batch.traces:
        return batch.traces[key]
    return torch.zeros_like(batch.traces["zigzag"])


def _pad(trace: torch.Tensor, steps: int) -> torch.Tensor:
    return torch.cat((trace, trace[-1:].expand(steps - trace.shape[0], *trace.shape[1:])))
