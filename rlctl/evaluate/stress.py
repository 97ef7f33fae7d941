"""A stress sweep's results: per disturbance level, scenario and controller, the numbers a
flight-safety reader asks first (compliance, joined, approach speed, worst case, and how
much of the flying the controller's own command did), as ``stress.csv`` and ``stress.md``."""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

from rlctl.evaluate.report import write_rows_csv
from rlctl.output.csv_values import truthy

STRESS_COLUMNS = [
    "disturbance",
    "level",
    "scenario",
    "controller",
    "episodes",
    "violating_episodes",
    "joined_share",
    "mean_approach_speed",
    "worst_time_to_join",
    "mean_own_share",
]
"""``stress.csv``: one row per (disturbance, level, scenario, controller). The worst time
to join is over the joined episodes (empty when none joined); the own share is the mean
share of steps flown on the controller's own heading (empty without attribution)."""


def _mean_or_nan(values: list[float]) -> float:
    return sum(values) / len(values) if values else math.nan


def level_stats(key: str, value: str, rows: list[dict]) -> list[dict]:
    """``STRESS_COLUMNS`` rows of one level's metrics rows, in the order they were flown."""
    grouped: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for row in rows:
        grouped[(row["scenario"], row["controller"])].append(row)
    out = []
    for (scenario, controller), mine in grouped.items():
        joined = [float(r["time_to_join"]) for r in mine if truthy(r["success"])]
        own = [float(r["own_share"]) for r in mine if r.get("own_share") not in (None, "")]
        out.append(
            {
                "disturbance": key,
                "level": value,
                "scenario": scenario,
                "controller": controller,
                "episodes": len(mine),
                "violating_episodes": sum(not truthy(r["compliant"]) for r in mine),
                "joined_share": len(joined) / len(mine),
                "mean_approach_speed": _mean_or_nan([float(r["approach_speed"]) for r in mine]),
                "worst_time_to_join": max(joined, default=math.nan),
                "mean_own_share": _mean_or_nan(own),
            }
        )
    return out


def write_stress_csv(path: Path, stats: list[dict]) -> None:
    """``stress.csv`` (``STRESS_COLUMNS``), written atomically."""
    write_rows_csv(path, STRESS_COLUMNS, stats)


def stress_cell(stat: dict) -> str:
    """``speed, worst`` then ``j x %`` (joined under 100 %), ``own x %`` (safeguards or
    supervisor flew some steps) and ``× n`` (n episodes broke the direction constraint)."""
    worst = stat["worst_time_to_join"]
    cell = f"{stat['mean_approach_speed']:.1f}, " + ("—" if math.isnan(worst) else f"{worst:.0f}")
    if stat["joined_share"] < 1:
        cell += f", j {100 * stat['joined_share']:.1f} %"
    own = stat["mean_own_share"]
    if not math.isnan(own) and own < 0.995:
        cell += f", own {100 * own:.0f} %"
    if stat["violating_episodes"]:
        cell += f", **× {stat['violating_episodes']}**"
    return cell


def stress_markdown(stats: list[dict], episodes: int) -> str:
    """One table per disturbance: a row per (scenario, controller), a column per level."""
    out = [
        "# Stress sweep\n",
        f"{episodes} episodes per scenario and controller, the same episodes at every level. "
        "A cell is the mean approach speed (m/s), then the worst time to join (s, over the "
        "joined episodes; — if none joined). `j` is the share joined where it is under "
        "100 %, `own` the share of steps flown on the controller's own heading where the "
        "safeguards or the supervisor flew others, **× n** the episodes that broke the "
        "direction constraint.\n",
    ]
    by_key: dict[str, list[dict]] = defaultdict(list)
    for stat in stats:
        by_key[stat["disturbance"]].append(stat)
    for key, mine in by_key.items():
        levels = list(dict.fromkeys(s["level"] for s in mine))
        cells: dict[tuple[str, str], dict[str, str]] = defaultdict(dict)
        for stat in mine:
            cells[(stat["scenario"], stat["controller"])][stat["level"]] = stress_cell(stat)
        out.append(f"## env.{key}\n")
        out.append("| scenario | controller | " + " | ".join(levels) + " |")
        out.append("|---|---|" + "---|" * len(levels))
        for (scenario, controller), by_level in cells.items():
            row = [by_level.get(level, "not run") for level in levels]
            out.append(f"| {scenario} | {controller} | " + " | ".join(row) + " |")
        out.append("")
    return "\n".join(out)
