"""Scenarios in parallel: forked worker processes, one scenario at a time each.

A control step of ``rlctl eval`` is bound by the fixed cost of each tensor op, which one
core pays: a second process is the only way to use a second core. Workers are forked, so
they start at once with the controllers already open (no re-import of torch, no second
read of the policy file), and run one torch thread each (as TorchRL's and PyTorch's own
data workers do), so that two of them share two cores. Results come back in input order.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Callable, Iterable, Iterator

import torch

_TASK: Callable | None = None
"""The function the forked workers call: set just before the fork, inherited by them."""


def default_workers(items: int) -> int:
    """One worker per CPU core this process may use, at most one per item."""
    return max(1, min(items, len(os.sched_getaffinity(0))))


def can_fork() -> bool:
    """Whether this platform forks (not Windows; macOS forks, but not safely here)."""
    return "fork" in multiprocessing.get_all_start_methods() and os.uname().sysname == "Linux"


def _start_worker() -> None:
    # Ctrl-C reaches the whole process group: the parent alone handles it (and stops us)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    torch.set_num_threads(1)


def _run_task(item):
    return _TASK(item)


def forked_map(function: Callable, items: Iterable, workers: int) -> Iterator:
    """``function(item)`` for each item, in order; in ``workers`` forked processes when
    ``workers > 1`` (``function``'s results must pickle: plain data, numpy arrays)."""
    items = list(items)
    if workers <= 1 or len(items) <= 1:
        yield from map(function, items)
        return
    global _TASK
    _TASK = function
    try:
        with multiprocessing.get_context("fork").Pool(workers, _start_worker) as pool:
            yield from pool.imap(_run_task, items)  # leaving the block terminates them
    finally:
        _TASK = None
