"""``compare.rrd``: every run in one recording, under ``/runs/<id>/...``, to overlay.

- ``/runs/<id>/learning/eval_approach_speed`` and ``/runs/<id>/learning/episode_reward``:
  scalars on the ``frames`` timeline;
- ``/runs/<id>/trajectories/<scenario>/rl/ep0/...``: one evaluated episode of the run's policy
  per scenario (same seed for every run, so the runs fly the same initial condition), with
  the layout of ``eval.rrd``;
- ``/runs/<id>/config``: the keys that define its group, as text.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from rlctl.compare.runs import Run
from rlctl.evaluate.runner import evaluate
from rlctl.output.recording import NORTH_UP, open_recording
from rlctl.policies.learned import load_actor
from rlctl.record.episode import Episode, log_episode
from rlctl.record.eval_recording import CONTROLLER_COLORS
from rlctl.schema.train import eval_config_for


def _escape(run_id: str) -> str:
    return run_id.replace("/", "_").replace(" ", "_")


def _trajectories(run: Run, scenarios: list[str]):
    """(episodes by scenario, training config) of the run's ``rl`` policy, or None."""
    try:
        _, train_cfg = load_actor(run.path)
    except Exception:  # an eval run, or a run without a policy file: metrics only
        return None
    ecfg = eval_config_for(train_cfg, scenarios, ["rl"], episodes=1, record=1)
    ecfg = replace(ecfg, device="cpu")  # one episode, wherever the run was trained
    ecfg = replace(ecfg, seed=0, policy=str(run.path))
    _, recorded = evaluate(ecfg)
    return {scenario: batch for (scenario, _), batch in recorded.items()}, train_cfg


WHOLE_RUN = rr.encodings.TimeRange(
    start=rr.encodings.TimeRangeBoundary.infinite(), end=rr.encodings.TimeRangeBoundary.infinite()
)
"""A learning curve's x axis: every frame, wherever the time cursor is."""
CURVES = {"eval_approach_speed": "eval approach speed (m/s)", "episode_reward": "episode reward"}


def compare_blueprint(curves: dict[str, list[str]]) -> rrb.Blueprint:
    """The learning curves (``curves[key]``: the entities logged, listed one by one, as
    rerun 0.41 matches no mid-path wildcard), trajectories beside them, on ``frames``."""
    views = [
        rrb.TimeSeriesView(
            name=title,
            contents=[f"+ {e}" for e in curves[key]],
            # learning curves rise from the left: the top-left corner is where they are not
            plot_legend=rrb.PlotLegend(corner=rrb.components.Corner2D.LeftTop),
            axis_x=rrb.TimeAxis(view_range=WHOLE_RUN),
        )
        for key, title in CURVES.items()
    ]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(*views),
            # from the root: a view does not apply the north-up mirror at its own origin
            rrb.Spatial2DView(name="example trajectories (north up)", contents=["+ /runs/**"]),
        ),
        rrb.TimePanel(timeline="frames", play_state="paused"),  # plots then fit all frames
        collapse_panels=False,
    )


def _log_learning(rec, base: str, run: Run, label: str, color) -> None:
    for key in CURVES:
        rows = [r for r in run.train_rows if r.get(key)]
        if not rows:
            continue
        frames = np.array([int(r["frames"]) for r in rows], dtype=np.int64)
        values = np.array([float(r[key]) for r in rows])
        rec.log(
            f"{base}/learning/{key}",
            rr.SeriesLines(colors=color, names=f"{run.id} ({label})"),
            static=True,
        )
        rec.send_columns(
            f"{base}/learning/{key}",
            indexes=[rr.TimeColumn("frames", sequence=frames)],
            columns=rr.Scalars.columns(scalars=values),
        )


def write_compare_recording(path: Path, groups: dict[str, list[Run]], run_id: str) -> None:
    """Every run's learning curves and one evaluated episode per scenario, in one file."""
    runs = [(label, r) for label, rs in groups.items() for r in rs]
    scenarios = sorted({row["scenario"] for _, r in runs for row in r.metrics})
    bases = [f"/runs/{_escape(run.id)}" for _, run in runs]
    curves = {
        key: [
            f"{base}/learning/{key}"
            for (_, run), base in zip(runs, bases, strict=True)
            if any(r.get(key) for r in run.train_rows)
        ]
        for key in CURVES
    }
    with open_recording(path, run_id, compare_blueprint(curves)) as rec:
        rec.log("/runs", NORTH_UP, static=True)
        for (label, run), base in zip(runs, bases, strict=True):
            color = CONTROLLER_COLORS[list(groups).index(label) % len(CONTROLLER_COLORS)]
            rec.log(
                f"{base}/config", rr.TextDocument(f"group: {label}\nrun: {run.path}"), static=True
            )
            _log_learning(rec, base, run, label, color)
            found = _trajectories(run, scenarios) if run.train_rows else None
            if found is None:
                continue
            batches, train_cfg = found
            for scenario, batch in batches.items():
                log_episode(
                    rec,
                    f"{base}/trajectories/{scenario}/rl/ep0",
                    Episode(batch.traces, 0, int(batch.lengths[0]), train_cfg.env.dt),
                    color=color,
                    label=f"{run.id} {scenario}",
                )
