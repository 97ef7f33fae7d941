"""Tables of an evaluation: metrics.csv (one row per episode), summary.json and summary.md."""

from __future__ import annotations

import csv
import io
import json
import math
from collections import Counter, defaultdict
from pathlib import Path

from rlctl.evaluate.metrics import ATTRIBUTION_COLUMNS, METRIC_COLUMNS
from rlctl.output.atomic import atomic_write_text
from rlctl.output.csv_values import truthy

CSV_COLUMNS = ["scenario", "controller", "flown_by", "episode", "seed", *METRIC_COLUMNS]
"""``flown_by``: the controller itself, or for ``reference`` the member that flew the episode."""


def write_metrics_csv(path: Path, rows: list[dict]) -> None:
    """``metrics.csv``, ``CSV_COLUMNS`` only."""
    write_rows_csv(path, CSV_COLUMNS, rows)


def write_rows_csv(path: Path, columns: list[str], rows: list[dict]) -> None:
    """A CSV of ``columns`` of ``rows``, atomically: NaN as empty, bools as 0/1, floats to
    6 significant digits."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: _fmt(row[k]) for k in columns})
    atomic_write_text(path, buf.getvalue())


def _fmt(value):
    if isinstance(value, float):
        return "" if math.isnan(value) else f"{value:.6g}"
    return int(value) if isinstance(value, bool) else value


def read_metrics_csv(path: Path) -> list[dict]:
    """The rows of a metrics.csv; every value is text (test booleans with ``truthy``)."""
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def summarize(rows: list[dict]) -> dict:
    """Per scenario, per controller: the paper's table entries."""
    groups: dict[str, dict[str, list[dict]]] = defaultdict(lambda: defaultdict(list))
    for row in rows:
        groups[row["scenario"]][row["controller"]].append(row)
    summary = {}
    for scenario, by_controller in groups.items():
        summary[scenario] = {}
        for controller, episodes in by_controller.items():
            n = len(episodes)
            speeds = [float(r["approach_speed"]) for r in episodes]
            joined = [float(r["time_to_join"]) for r in episodes if truthy(r["success"])]
            violating = sum(not truthy(r["compliant"]) for r in episodes)
            summary[scenario][controller] = {
                "episodes": n,
                "mean_approach_speed": sum(speeds) / n,
                "compliant": violating == 0,
                "violating_episodes": violating,
                "success_rate": len(joined) / n,
                "worst_time_to_join": max(joined) if len(joined) == n else None,
                "mean_time_to_join": sum(joined) / len(joined) if joined else None,
                "mean_zigzags": sum(float(r["zigzags"]) for r in episodes) / n,
                "mean_out_of_grid_steps": sum(float(r.get("out_of_grid", 0)) for r in episodes) / n,
                **{f"mean_{k}": _mean(episodes, k) for k in ATTRIBUTION_COLUMNS},
                "mean_bound_share": _bound_share(episodes),
                "unjoinable_episodes": sum(_unjoinable(r) for r in episodes),
                "mean_turns_seen": _mean(episodes, "turns_seen"),
                "flown_by": _flown_by(episodes, controller),
            }
    return summary


def _flown_by(rows: list[dict], controller: str) -> dict[str, float] | None:
    """Share of episodes each member flew, most first, where others than ``controller``
    flew them (the reference); None otherwise."""
    names = [r.get("flown_by") or controller for r in rows]
    if all(name == controller for name in names):
        return None
    counts = Counter(names).most_common()
    return {name: k / len(rows) for name, k in counts}


def _bound_share(rows: list[dict]) -> float | None:
    """Mean over joined episodes of lower bound / time to join: 1 = at the certified limit."""
    shares = [
        float(r["time_bound"]) / float(r["time_to_join"])
        for r in rows
        if truthy(r["success"]) and r.get("time_bound") not in (None, "")
    ]
    shares = [s for s in shares if math.isfinite(s)]  # a violating join may beat an inf bound
    return sum(shares) / len(shares) if shares else None


def _unjoinable(row: dict) -> bool:
    """No compliant controller can join this episode within its time limit: its certified
    lower bound on the time to join is infinite (beyond ``max_steps``)."""
    return row.get("time_bound") not in (None, "") and math.isinf(float(row["time_bound"]))


def _mean(rows: list[dict], key: str) -> float | None:
    """Mean of a column over the rows that have it (None when none does)."""
    values = [float(r[key]) for r in rows if r.get(key) not in (None, "")]
    values = [v for v in values if not math.isnan(v)]
    return sum(values) / len(values) if values else None


def write_summary(run_dir: Path, summary: dict) -> str:
    """Write ``summary.json`` and ``summary.md`` into ``run_dir``; returns the markdown."""
    atomic_write_text(run_dir / "summary.json", json.dumps(summary, indent=2) + "\n")
    text = summary_markdown(summary)
    atomic_write_text(run_dir / "summary.md", text)
    return text


def _pct(share: float | None) -> str:
    return "—" if share is None else f"{100 * share:.1f}"


def summary_markdown(summary: dict) -> str:
    """The paper's table style: controllers as columns, x where the constraint broke."""
    out = []
    for scenario, by_controller in summary.items():
        names = list(by_controller)
        n = next(iter(by_controller.values()))["episodes"]
        out.append(f"### {scenario} ({n} episodes)\n")
        out.append("| metric | " + " | ".join(names) + " |")
        out.append("|---" * (len(names) + 1) + "|")
        cells = {
            "mean approach speed (m/s)": lambda s: (
                f"{s['mean_approach_speed']:.1f}"
                if s["compliant"]
                else f"× ({s['mean_approach_speed']:.1f})"
            ),
            "episodes breaking d_swarm·d_drone ≥ 0": lambda s: str(s["violating_episodes"]),
            "joined": lambda s: f"{100 * s['success_rate']:.1f} %",
            "worst-case time to join (s)": lambda s: (
                f"{s['worst_time_to_join']:.0f}" if s["worst_time_to_join"] is not None else "—"
            ),
            "mean zigzags": lambda s: f"{s['mean_zigzags']:.1f}",
            # the bound holds for compliant flight only: a violating controller may beat it
            "lower bound / time to join (mean %, joined)": lambda s: (
                _pct(s["mean_bound_share"])
                if s["compliant"]
                else f"× ({_pct(s['mean_bound_share'])})"
            ),
        }
        shares = [s["mean_own_share"] for s in by_controller.values()]
        if any(share is not None and share < 1.0 for share in shares):
            cells["own command flown (% of steps)"] = lambda s: _pct(s["mean_own_share"])
            for rule in ("direction", "convergence", "speed"):
                cells[f"{rule} safeguard acted (% of steps)"] = lambda s, r=rule: _pct(
                    s[f"mean_{r}_share"]
                )
        if any(s["mean_rl_zone_share"] is not None for s in by_controller.values()):
            cells["DISCRETE RL flew, supervised (% of steps)"] = lambda s: _pct(
                s["mean_rl_zone_share"]
            )
        if any(s.get("flown_by") for s in by_controller.values()):
            cells["flown by (% of episodes)"] = lambda s: (
                ", ".join(
                    f"{name} {f'{100 * share:.0f}' if share >= 0.005 else '<1'}"
                    for name, share in s["flown_by"].items()
                )
                if s.get("flown_by")
                else "—"
            )
        if any(s.get("unjoinable_episodes") for s in by_controller.values()):
            # the scenario's time limit, not the controller: say so where it costs "joined"
            cells["episodes no controller can join in time (certified)"] = lambda s: str(
                s.get("unjoinable_episodes", 0)
            )
        if any(s["mean_out_of_grid_steps"] > 0 for s in by_controller.values()):
            cells["mean steps off the grid (clamped)"] = lambda s: (
                f"{s['mean_out_of_grid_steps']:.1f}"
            )
        for label, cell in cells.items():
            out.append(f"| {label} | " + " | ".join(cell(by_controller[c]) for c in names) + " |")
        out.append("")
    out.append("× = the direction constraint broke in at least one episode (value in brackets).")
    out.append("— = at least one episode did not join within the time limit.")
    return "\n".join(out) + "\n"
