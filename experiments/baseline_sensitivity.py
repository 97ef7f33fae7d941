"""PROPORTIONAL's gain, chosen on the training scenario: the sensitivity table of a sweep.

    rlctl eval -m record.episodes=0 progress=false \\
        scenarios=[train,catch_up,spawn_ahead,close_up,full_trajectory,turning] \\
        controllers=[proportional,proportional+safeguards] \\
        control.gain=0.005,0.01,0.02,0.03,0.05,0.07,0.1,0.15,0.2,0.3,0.5,0.7,1.0 \\
        episodes=300 hydra.sweep.dir=outputs/gain_sweep
    python experiments/baseline_sensitivity.py outputs/gain_sweep > experiments/results/baselines.md

The chosen gain is the one with the best mean approach speed on ``train`` among the gains
that are compliant and join every episode there; the test scenarios are shown, never used.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from omegaconf import OmegaConf

SELECT_ON = "train"


def _jobs(sweep: Path) -> list[tuple[float, dict]]:
    jobs = []
    for job in sorted(p for p in sweep.iterdir() if (p / "summary.json").exists()):
        gain = float(OmegaConf.load(job / ".hydra/config.yaml").control.gain)
        jobs.append((gain, json.loads((job / "summary.json").read_text())))
    return sorted(jobs, key=lambda j: j[0])


def _cell(s: dict) -> str:
    speed = f"{s['mean_approach_speed']:.1f}"
    if not s["compliant"]:
        return f"× ({speed})"
    worst = s["worst_time_to_join"]
    return (
        f"{speed} / {worst:.0f} s"
        if worst is not None
        else f"{speed} / — ({s['success_rate']:.0%})"
    )


def _eligible(s: dict) -> bool:
    return s["compliant"] and s["success_rate"] == 1.0


def main(sweep: Path) -> str:
    jobs = _jobs(sweep)
    scenarios = list(jobs[0][1])
    controllers = list(jobs[0][1][SELECT_ON])
    out = [
        f"Gain sweep `{sweep}`: mean approach speed (m/s) / worst-case time to join, "
        f"{jobs[0][1][SELECT_ON][controllers[0]]['episodes']} episodes per cell, seed 0. "
        f"Selected on `{SELECT_ON}` only (best mean among compliant gains that join every "
        "episode); × = broke the direction constraint, — = not every episode joined.\n",
    ]
    for controller in controllers:
        ok = [
            (s[SELECT_ON][controller]["mean_approach_speed"], g)
            for g, s in jobs
            if _eligible(s[SELECT_ON][controller])
        ]
        best = max(ok)[1] if ok else None
        out.append(f"### {controller}: best gain on `{SELECT_ON}` = {best}\n")
        out.append("| gain (1/s) | " + " | ".join(scenarios) + " |")
        out.append("|---" * (len(scenarios) + 1) + "|")
        for gain, summary in jobs:
            mark = " **(selected)**" if gain == best else ""
            cells = [_cell(summary[sc][controller]) for sc in scenarios]
            out.append(f"| {gain:g}{mark} | " + " | ".join(cells) + " |")
        out.append("")
    return "\n".join(out)


if __name__ == "__main__":
    print(main(Path(sys.argv[1])))
