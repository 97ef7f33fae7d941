"""Report figures (matplotlib, headless)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from rlctl.io import atomic_path  # noqa: E402


def approach_speed_boxplot(path: Path, rows: list[dict]) -> None:
    """Box plots of the approach speed per scenario, one box per controller (paper annex)."""
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    fig, axes = plt.subplots(
        1, len(scenarios), figsize=(3.2 * len(scenarios) + 1, 3.6), squeeze=False
    )
    for ax, scenario in zip(axes[0], scenarios, strict=True):
        data = [
            [
                float(r["approach_speed"])
                for r in rows
                if r["scenario"] == scenario and r["controller"] == c
            ]
            for c in controllers
        ]
        ax.boxplot(data, showfliers=True)
        ax.set_xticks(range(1, len(controllers) + 1), controllers, rotation=30, ha="right")
        ax.set_title(scenario)
        ax.grid(axis="y", alpha=0.3)
    axes[0][0].set_ylabel("approach speed (m/s)")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)


def learning_curve(path: Path, train_csv: Path) -> None:
    """Episode reward and periodic eval approach speed against frames."""
    import csv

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
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)


def allocation_map(path: Path, supervisor) -> None:
    """The supervisor's zones in the drone-minus-set-position plane, coloured by controller."""
    from rlctl.controllers.supervisor import drawing_radius, zone_polygon

    colours = {"rl": "tab:blue", "proportional": "tab:green", "pursuit": "tab:orange"}
    r_max = drawing_radius(supervisor)
    fig, ax = plt.subplots(figsize=(6, 6))
    for zone in supervisor.zones:
        xy = [(x / 1000, y / 1000) for x, y in zone_polygon(zone, r_max)]
        ax.fill(
            *zip(*xy, strict=True),
            color=colours.get(zone.controller, "0.6"),
            alpha=0.35,
            label=f"{zone.name}: {zone.controller}",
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
    ax.set_title(f"allocation map '{supervisor.name}'")
    ax.legend(fontsize=8, loc="upper left")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=100)
    plt.close(fig)
