"""One table of a stress sweep: every scenario x controller, one column per run (level).

``rlctl stress`` does the sweep and its tables in one command; this script tabulates
``rlctl eval`` run directories made by hand (the tables of experiments/results/realism/).

    python experiments/stress_table.py RUN_DIR [RUN_DIR ...] --label KEY [--label KEY ...]

Each RUN_DIR is an ``rlctl eval`` run directory (a sweep's job directories, in order).
A cell is the mean approach speed (m/s) and the worst time to join (s); ``× n`` marks n
episodes that broke the direction constraint, ``j x %`` the share joined where it is under
100 %. The column title is the run's value of each ``--label`` config key.
"""

from __future__ import annotations

import argparse
import math
from collections import defaultdict
from pathlib import Path

from rlctl.compare.runs import load_run
from rlctl.output.csv_values import truthy


def _cell(rows: list[dict]) -> str:
    speed = sum(float(r["approach_speed"]) for r in rows) / len(rows)
    joined = [r for r in rows if truthy(r["success"])]
    worst = max((float(r["time_to_join"]) for r in joined), default=math.nan)
    cell = f"{speed:.1f}, {worst:.0f}" if joined else f"{speed:.1f}, —"
    share = len(joined) / len(rows)
    if share < 1:
        cell += f", j {100 * share:.1f} %"
    violating = sum(r["direction_violations"] != "0" for r in rows)
    if violating:
        cell += f", **× {violating}**"
    return cell


def stress_table(runs: list[Path], labels: list[str]) -> str:
    """The markdown table of ``runs`` (columns in order)."""
    titles, cells = [], defaultdict(dict)
    for path in runs:
        run = load_run(path, None)
        titles.append(", ".join(f"{k.split('.')[-1]} {run.config[k]}" for k in labels))
        grouped = defaultdict(list)
        for row in run.metrics:
            grouped[(row["scenario"], row["controller"])].append(row)
        for key, rows in grouped.items():
            cells[key][len(titles) - 1] = _cell(rows)
    lines = ["| scenario | controller | " + " | ".join(titles) + " |"]
    lines.append("|---|---|" + "---|" * len(titles))
    for (scenario, controller), by_run in cells.items():
        row = [by_run.get(i, "not run") for i in range(len(titles))]
        lines.append(f"| {scenario} | {controller} | " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--label", action="append", required=True)
    args = parser.parse_args()
    print(stress_table(args.runs, args.label), end="")


if __name__ == "__main__":
    main()
