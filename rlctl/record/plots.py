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
