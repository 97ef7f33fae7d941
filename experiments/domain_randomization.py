"""One controller from several ``rlctl stress`` runs side by side, level by level.

    python experiments/domain_randomization.py --controller rl \
        LABEL=STRESS_RUN_DIR [LABEL=STRESS_RUN_DIR ...] > table.md

Each run's ``stress.csv`` gives the controller's cell (``rlctl.evaluate.stress.stress_cell``)
at every (disturbance, level, scenario); a row per (disturbance, level, scenario), a column
per run. Used to set policies trained with ``env.randomize`` beside the nominal one on the
same episodes (experiments/results/realism/stress/domain_randomization.md).
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from rlctl.evaluate.stress import STRESS_COLUMNS, stress_cell

NUMBERS = {
    "episodes": int,
    "violating_episodes": int,
    "joined_share": float,
    "mean_approach_speed": float,
    "worst_time_to_join": lambda v: float(v) if v else float("nan"),
    "mean_own_share": lambda v: float(v) if v else float("nan"),
}


def read_stress(path: Path, controller: str) -> dict[tuple[str, str, str], dict]:
    """(disturbance, level, scenario) -> the typed ``stress.csv`` row of ``controller``."""
    with open(path / "stress.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert rows and list(rows[0]) == STRESS_COLUMNS, f"{path}: not a stress.csv"
    return {
        (r["disturbance"], r["level"], r["scenario"]): {
            k: NUMBERS.get(k, str)(v) for k, v in r.items()
        }
        for r in rows
        if r["controller"] == controller
    }


def side_by_side(runs: dict[str, Path], controller: str) -> str:
    """The markdown table: the first run's rows, in its order."""
    cells = {label: read_stress(path, controller) for label, path in runs.items()}
    first = next(iter(cells.values()))
    lines = ["| disturbance | level | scenario | " + " | ".join(cells) + " |"]
    lines.append("|---|---|---|" + "---|" * len(cells))
    for key in first:
        row = [stress_cell(by[key]) if key in by else "not run" for by in cells.values()]
        lines.append(f"| {key[0]} | {key[1]} | {key[2]} | " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controller", default="rl")
    parser.add_argument("runs", nargs="+", help="LABEL=STRESS_RUN_DIR")
    args = parser.parse_args()
    runs = dict(item.split("=", 1) for item in args.runs)
    print(side_by_side({k: Path(v) for k, v in runs.items()}, args.controller), end="")


if __name__ == "__main__":
    main()
