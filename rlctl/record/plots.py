"""Report figures: approach-speed box plots, the learning curve, the allocation map."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from rlctl.output.csv_values import truthy
from rlctl.output.figures import plt, save_figure
from rlctl.record.episode import OTHER_ZONE_COLOR, ZONE_COLORS


def box_data(rows: list[dict], scenario: str, controllers: list[str]):
    """Per controller on ``scenario``: approach speeds, tick label, violating episodes."""
    mine = [
        [r for r in rows if r["scenario"] == scenario and r["controller"] == c] for c in controllers
    ]
    violating = [sum(not truthy(r["compliant"]) for r in rs) for rs in mine]
    labels = [f"× {c} ({k})" if k else c for c, k in zip(controllers, violating, strict=True)]
    return [[float(r["approach_speed"]) for r in rs] for rs in mine], labels, violating


def approach_speed_boxplot(path: Path, rows: list[dict]) -> None:
    """Box plots of the approach speed per scenario, one box per controller (paper annex).

    A controller that broke the direction constraint in any episode is drawn red with its
    label marked "× (k)", k its violating episodes: its speed was not earned compliantly.
    """
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    fig, axes = plt.subplots(
        1, len(scenarios), figsize=(3.2 * len(scenarios) + 1, 3.6), squeeze=False
    )
    for ax, scenario in zip(axes[0], scenarios, strict=True):
        data, labels, violating = box_data(rows, scenario, controllers)
        boxes = ax.boxplot(data, showfliers=True, patch_artist=True)
        for box, k in zip(boxes["boxes"], violating, strict=True):
            box.set_facecolor("#f4a3a3" if k else "white")
        ax.set_xticks(range(1, len(controllers) + 1), labels, rotation=30, ha="right")
        for tick, k in zip(ax.get_xticklabels(), violating, strict=True):
            tick.set_color("#c00000" if k else "black")
        ax.set_title(scenario)
        ax.grid(axis="y", alpha=0.3)
    axes[0][0].set_ylabel("approach speed (m/s)")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)


LEARNING_PANELS = [
    ("reward per finished episode", ["episode_reward"]),
    ("eval approach speed (m/s)", ["eval_approach_speed"]),
    ("losses", ["loss_actor", "loss_qvalue", "loss_objective", "loss_critic"]),
    ("temperature, entropy, entropy loss", ["alpha", "entropy", "loss_alpha", "loss_entropy"]),
]
"""Panels of ``learning_curve.png``: each plots the columns of train.csv it finds (SAC's or
PPO's), so one figure serves both algorithms."""


def learning_curve(path: Path, train_csv: Path) -> None:
    """The columns of ``train.csv`` against frames, wall-clock minutes on a top axis.

    Every point is marked, so a short run (one eval, a few batches) still shows; a panel
    with nothing to show yet says so instead of staying blank.
    """
    with open(train_csv, newline="") as f:
        rows = list(csv.DictReader(f))
    fig, axes = plt.subplots(2, 2, figsize=(11, 7))
    scenario = next((r["eval_scenario"] for r in rows if r.get("eval_scenario")), "")
    for ax, (title, keys) in zip(axes.flat, LEARNING_PANELS, strict=True):
        for key in keys:
            points = [(int(r["frames"]), float(r[key])) for r in rows if r.get(key)]
            if points:
                ax.plot(*zip(*points, strict=True), marker=".", lw=1, label=key)
        label = f"{title} — {scenario}" if "eval" in title and scenario else title
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("frames")
        ax.grid(alpha=0.3)
        if not ax.lines:
            ax.text(0.5, 0.5, "nothing logged yet", ha="center", transform=ax.transAxes)
        elif len(ax.lines) > 1:
            ax.legend(fontsize=7)
        _wall_clock_axis(ax, rows)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)


def _wall_clock_axis(ax, rows: list[dict]) -> None:
    """A top axis in wall-clock time (minutes, or seconds for a run under two minutes),
    read off train.csv's ``wall_time`` at each frame."""
    timed = [(int(r["frames"]), float(r["wall_time"])) for r in rows if r.get("wall_time")]
    if len(timed) < 2:
        return
    frames, seconds = (np.array(v, dtype=float) for v in zip(*timed, strict=True))
    unit, scale = ("min", 60.0) if seconds[-1] >= 120 else ("s", 1.0)
    clock = seconds / scale
    top = ax.secondary_xaxis(
        "top",
        functions=(
            lambda f: _extrapolate(f, frames, clock),
            lambda t: _extrapolate(t, clock, frames),
        ),
    )
    top.set_xlabel(f"wall clock ({unit})", fontsize=8)


def _extrapolate(x, xp: np.ndarray, fp: np.ndarray) -> np.ndarray:
    """``np.interp``, continued linearly past both ends (an axis must stay invertible)."""
    x = np.asarray(x, dtype=float)
    y = np.interp(x, xp, fp)
    low = fp[0] + (x - xp[0]) * (fp[1] - fp[0]) / (xp[1] - xp[0])
    high = fp[-1] + (x - xp[-1]) * (fp[-1] - fp[-2]) / (xp[-1] - xp[-2])
    return np.where(x < xp[0], low, np.where(x > xp[-1], high, y))


def allocation_map(path: Path, zones: list[tuple[str, str, list]], name: str) -> None:
    """Zones ``(name, controller, outline in m)`` in the drone-minus-set-position plane."""
    r_max = max(math.hypot(x, y) for _, _, outline in zones for x, y in outline)
    fig, ax = plt.subplots(figsize=(6, 6))
    for zone_name, controller, outline in zones:
        xy = [(x / 1000, y / 1000) for x, y in outline]
        ax.fill(
            *zip(*xy, strict=True),
            color=[c / 255 for c in ZONE_COLORS.get(controller, OTHER_ZONE_COLOR)],
            alpha=0.35,
            label=f"{zone_name}: {controller}",
        )
    ax.plot([0], [0], "k*", markersize=12, label="set position")
    ax.annotate(
        "swarm",
        xy=(0.9 * r_max / 1000, -0.9 * r_max / 1000),
        xytext=(0.5 * r_max / 1000, -0.9 * r_max / 1000),
        arrowprops={"arrowstyle": "->"},
    )
    ax.set_aspect("equal")
    ax.set_xlabel("x: drone - set position, along the swarm (km)")
    ax.set_ylabel("y (km)")
    ax.set_title(f"allocation map '{name}'")
    ax.legend(fontsize=8, loc="upper left")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path, dpi=100)


def stress_plot(path: Path, stats: list[dict]) -> None:
    """A stress sweep (``rlctl.evaluate.stress`` rows): one panel per (disturbance,
    scenario), mean approach speed against level, a line per controller; a level where
    a controller broke the direction constraint in any episode is ringed red."""
    keys = list(dict.fromkeys(s["disturbance"] for s in stats))
    scenarios = list(dict.fromkeys(s["scenario"] for s in stats))
    controllers = list(dict.fromkeys(s["controller"] for s in stats))
    fig, axes = plt.subplots(
        len(keys),
        len(scenarios),
        figsize=(3.4 * len(scenarios) + 2.2, 2.8 * len(keys)),
        squeeze=False,
    )
    for row, key in zip(axes, keys, strict=True):
        levels = list(dict.fromkeys(s["level"] for s in stats if s["disturbance"] == key))
        for ax, scenario in zip(row, scenarios, strict=True):
            for color, controller in enumerate(controllers):
                mine = {
                    s["level"]: s
                    for s in stats
                    if (s["disturbance"], s["scenario"], s["controller"])
                    == (key, scenario, controller)
                }
                x = [i for i, level in enumerate(levels) if level in mine]
                y = [mine[levels[i]]["mean_approach_speed"] for i in x]
                ax.plot(x, y, marker="o", ms=3, color=f"C{color}", label=controller)
                bad = [i for i in x if mine[levels[i]]["violating_episodes"]]
                bad_y = [mine[levels[i]]["mean_approach_speed"] for i in bad]
                ax.scatter(bad, bad_y, s=60, facecolors="none", edgecolors="red", zorder=3)
            ax.set_xticks(range(len(levels)), levels, fontsize=7)
            ax.set_title(f"{scenario}: env.{key}", fontsize=8)
            ax.tick_params(labelsize=7)
        row[0].set_ylabel("approach speed (m/s)", fontsize=8)
    axes[0][-1].legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    fig.suptitle("stress: red ring = direction constraint broken in an episode", fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.35 / fig.get_figheight()))  # room for the title
    save_figure(fig, path)
