"""Scenarios in parallel: forked worker processes, one scenario at a time each.

A control step of ``rlctl eval`` is bound by the fixed cost of each tensor op, which one
core pays: a second process is the only way to use a second core. Workers are forked, so
they start at once with the controllers already open (no re-import of torch, no second
read of the policy file), and run one torch thread each (as PyTorch's data workers do),
so that two of them share two cores. Results come back in input order. A worker that
dies (killed, out of memory) fails the run at once (``BrokenProcessPool``), and Ctrl-C,
which reaches the whole process group, stops the workers' tasks as it stops ours.
"""

from __future__ import annotations

import multiprocessing
import sys
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor

import torch

from rlctl.output.progress import sweep_job_tag

_TASK: Callable | None = None
"""The function the forked workers call: set just before the fork, inherited by them."""


def may_fork() -> bool:
    """Whether forking workers is safe and worth it here: Linux, not a daemonic process
    (which may have no children), not a sweep job (the launcher already fills the cores),
    not beside Ray's threads."""
    ray = sys.modules.get("ray")
    return (
        sys.platform == "linux"
        and not multiprocessing.current_process().daemon
        and sweep_job_tag() is None
        and not (ray is not None and ray.is_initialized())
    )


def _start_worker() -> None:
    torch.set_num_threads(1)


def _run_task(item):
    return _TASK(item)


def forked_map(function: Callable, items: Iterable, workers: int) -> Iterator:
    """``function(item)`` for each item, in order; in ``workers`` forked processes when
    ``workers > 1`` (``function``'s results must pickle: plain data, numpy arrays). An
    error in a worker is raised here as it was raised there, its remote traceback kept
    as a note (not as a cause: the CLI's one-line report prints a cause's first line)."""
    items = list(items)
    if workers <= 1 or len(items) <= 1:
        yield from map(function, items)
        return
    global _TASK
    _TASK = function
    context = multiprocessing.get_context("fork")
    try:
        with ProcessPoolExecutor(workers, context, _start_worker) as pool:
            try:
                yield from pool.map(_run_task, items)
            except Exception as err:
                if err.__cause__ is not None:
                    err.add_note(str(err.__cause__))
                    err.__cause__ = None
                raise
    finally:
        _TASK = None
