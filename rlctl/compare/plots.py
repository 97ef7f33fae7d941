"""``compare.png``: learning curves with 95 % bands per group, box plots per scenario."""

from __future__ import annotations

from pathlib import Path

from rlctl.compare.runs import Run
from rlctl.compare.stats import iqm_ci
from rlctl.output.figures import plt, save_figure


def _curve(run: Run) -> dict[int, float]:
    return {
        int(r["frames"]): float(r["eval_approach_speed"])
        for r in run.train_rows
        if r.get("eval_approach_speed")
    }


def _learning_curves(ax, groups: dict[str, list[Run]]) -> None:
    """Periodic eval approach speed over frames: IQM and 95 % interval across runs."""
    for label, runs in groups.items():
        curves = [c for c in map(_curve, runs) if c]
        if not curves:
            continue
        frames = sorted(set.intersection(*(set(c) for c in curves)))
        stats = [iqm_ci([c[f] for c in curves]) for f in frames]
        mid = [m for m, _, _ in stats]
        ax.plot(frames, mid, marker="o", label=f"{label} ({len(curves)} runs)")
        if all(low is not None for _, low, _ in stats):
            ax.fill_between(frames, [s[1] for s in stats], [s[2] for s in stats], alpha=0.2)
    ax.set_xlabel("frames")
    ax.set_ylabel("periodic eval approach speed (m/s)")
    ax.set_title("learning curves (IQM, 95 % bootstrap CI)")
    ax.grid(alpha=0.3)
    if ax.lines:  # below the axes: a legend inside covers the curves it names
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=1)


def comparison_figure(path: Path, groups: dict[str, list[Run]], controller: str = "rl") -> None:
    """Write ``compare.png``: learning curves per group, then a box plot per scenario.

    Curves: periodic eval approach speed (m/s) over frames, IQM and its 95 % bootstrap
    interval across the runs, at the frames all of them logged; left out when no run
    trained (``rlctl eval`` runs only). Box plots: every episode of ``controller``, all
    runs pooled.
    """
    scenarios = sorted({r["scenario"] for runs in groups.values() for x in runs for r in x.metrics})
    trained = any(_curve(r) for runs in groups.values() for r in runs)
    panels = int(trained) + len(scenarios)
    fig, axes = plt.subplots(1, panels, figsize=(5 * panels, 4.2), squeeze=False)
    if trained:
        _learning_curves(axes[0][0], groups)
    for ax, scenario in zip(axes[0][int(trained) :], scenarios, strict=True):
        data, labels = [], []
        for label, runs in groups.items():
            speeds = [
                float(r["approach_speed"])
                for x in runs
                for r in x.metrics
                if r["scenario"] == scenario and r["controller"] == controller
            ]
            if speeds:
                data.append(speeds)
                labels.append(label)
        if data:
            ax.boxplot(data, showfliers=False)
            ax.set_xticks(range(1, len(labels) + 1), labels, rotation=20, fontsize=7, ha="right")
        ax.set_title(f"{scenario}: {controller}, all episodes of all runs")
        ax.set_ylabel("approach speed (m/s)")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path, dpi=90)
