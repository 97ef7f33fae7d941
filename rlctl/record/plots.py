"""Report figures: approach-speed box plots, the learning curve, the allocation map."""

from __future__ import annotations

import csv
import math
from pathlib import Path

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


def learning_curve(path: Path, train_csv: Path) -> None:
    """Episode reward and periodic eval approach speed against frames."""
    with open(train_csv, newline="") as f:
        rows = list(csv.DictReader(f))
    fig, (ax_r, ax_e) = plt.subplots(1, 2, figsize=(10, 3.6))
    frames = [int(r["frames"]) for r in rows if r["episode_reward"]]
    ax_r.plot(frames, [float(r["episode_reward"]) for r in rows if r["episode_reward"]], lw=1)
    ax_r.set_xlabel("frames")
    ax_r.set_ylabel("reward per finished episode")
    evals = [r for r in rows if r["eval_approach_speed"]]
    ax_e.plot(
        [int(r["frames"]) for r in evals],
        [float(r["eval_approach_speed"]) for r in evals],
        marker="o",
    )
    ax_e.set_xlabel("frames")
    ax_e.set_ylabel(
        f"eval approach speed (m/s){' — ' + evals[0]['eval_scenario'] if evals else ''}"
    )
    for ax in (ax_r, ax_e):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)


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
