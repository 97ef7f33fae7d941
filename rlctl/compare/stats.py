"""Statistics across runs, a seed being one sample: the interquartile mean (IQM) and its
95 % percentile-bootstrap interval, and the probability of improvement, as rliable defines
them (Agarwal et al., 2021), beside the plain mean.

The IQM is the mean of the middle half of the runs (rliable's ``aggregate_iqm`` is
``scipy.stats.trim_mean(scores, 0.25)``), so one lucky or failed seed moves it less than
the mean; the bootstrap makes no normality assumption. Both come from SciPy, whose
bootstrap is vectorized (rliable's loops in Python, ~0.4 s per interval here) and seeded:
the same runs give the same interval.
"""

from __future__ import annotations

import numpy as np
from scipy import stats

BOOTSTRAP_REPS = 2000
"""Bootstrap resamples per interval (rliable's examples use 2000 to 50000)."""


def iqm(values, axis: int = -1):
    """Mean of the middle half (25 % cut at each end)."""
    return stats.trim_mean(values, 0.25, axis=axis)


def iqm_ci(values: list[float]) -> tuple[float, float | None, float | None]:
    """(IQM, low, high) of ``values`` (one per run); no interval from a single run."""
    scores = np.asarray(values, dtype=float)
    point = float(iqm(scores))
    if len(scores) < 2:
        return point, None, None
    if np.ptp(scores) == 0:  # every run the same: the interval is that value
        return point, point, point
    res = stats.bootstrap(
        (scores,),
        iqm,
        n_resamples=BOOTSTRAP_REPS,
        confidence_level=0.95,
        method="percentile",
        vectorized=True,
        rng=np.random.default_rng(0),
    )
    return point, float(res.confidence_interval.low), float(res.confidence_interval.high)


def _improvement(x, y, axis: int = -1):
    """P(X > Y) + P(X = Y) / 2 of two samples (the last axis holds the runs)."""
    x, y = np.moveaxis(x, axis, -1), np.moveaxis(y, axis, -1)
    above = (x[..., :, None] > y[..., None, :]).mean(axis=(-2, -1))
    tied = (x[..., :, None] == y[..., None, :]).mean(axis=(-2, -1))
    return above + 0.5 * tied


def probability_of_improvement(
    x: list[float], y: list[float]
) -> tuple[float, float | None, float | None]:
    """(P, low, high): the probability that a run of X scores above a run of Y (ties count
    half), rliable's per-task definition (the Mann-Whitney U statistic over n m pairs), and
    its 95 % percentile-bootstrap interval (X and Y resampled independently). No interval
    when either side has a single run."""
    xs, ys = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    point = float(_improvement(xs, ys))
    if len(xs) < 2 or len(ys) < 2:
        return point, None, None
    if np.ptp(xs) == 0 and np.ptp(ys) == 0:  # nothing to resample: the interval is the point
        return point, point, point
    res = stats.bootstrap(
        (xs, ys),
        _improvement,
        n_resamples=BOOTSTRAP_REPS,
        confidence_level=0.95,
        method="percentile",
        vectorized=True,
        paired=False,
        rng=np.random.default_rng(0),
    )
    return point, float(res.confidence_interval.low), float(res.confidence_interval.high)
