"""The comparison table: per group, controller and scenario, statistics across runs.

Each run contributes its mean approach speed (a seed is one sample): the table gives their
mean, their IQM and its 95 % bootstrap interval, and the probability that the learned
controller beats each baseline (``rlctl.compare.stats``).
"""

from __future__ import annotations

from statistics import mean

from rlctl.compare.runs import Run
from rlctl.compare.stats import iqm_ci, probability_of_improvement
from rlctl.output.csv_values import truthy

MIN_SEEDS = 3
"""Below this many runs a group's interval is flagged in compare.md."""

COLUMNS = [
    "group",
    "controller",
    "scenario",
    "runs",
    "mean_approach_speed",
    "iqm_approach_speed",
    "ci95_low",
    "ci95_high",
    "compliant_runs",
    "violating_episodes",
    "joined_fraction",
    "own_share",
    "worst_time_to_join",
    "mean_wall_time",
    "run_ids",
]


def run_means(run: Run) -> dict[tuple[str, str], dict]:
    """Per (controller, scenario): the run's own numbers over its episodes."""
    by = {}
    for row in run.metrics:
        by.setdefault((row["controller"], row["scenario"]), []).append(row)
    out = {}
    for key, rows in by.items():
        joined = [float(r["time_to_join"]) for r in rows if truthy(r["success"])]
        own = [r.get("own_share") for r in rows]
        out[key] = {
            "own": None if None in own or "" in own else mean(float(v) for v in own),
            "speed": mean(float(r["approach_speed"]) for r in rows),
            "violating": sum(not truthy(r["compliant"]) for r in rows),
            "episodes": len(rows),
            "joined": len(joined),
            "worst": max(joined) if len(joined) == len(rows) else None,
        }
    return out


def comparison_rows(groups: dict[str, list[Run]]) -> list[dict]:
    """One row per (group, controller, scenario), keyed by ``COLUMNS``; a run is one sample.

    ``ci95_low``/``ci95_high`` (the IQM's interval) are None for a single run;
    ``worst_time_to_join`` (s) is None unless every episode of every run joined;
    ``mean_wall_time`` (s) averages the group's training runs; ``own_share`` is the mean
    share of steps on which the controller's own heading was flown (the direction and
    convergence rules did not override it; ``metrics.csv``'s ``own_share``), None for runs
    from before the attribution columns.
    """
    rows = []
    for label, runs in groups.items():
        per_run = [run_means(r) for r in runs]
        keys = sorted(set().union(*per_run), key=lambda k: (k[1], k[0]))
        for controller, scenario in keys:
            stats = [m[(controller, scenario)] for m in per_run if (controller, scenario) in m]
            speeds = [s["speed"] for s in stats]
            iqm, low, high = iqm_ci(speeds)
            worst = [s["worst"] for s in stats]
            walls = [r.wall_time for r in runs if r.wall_time is not None]
            own = [s["own"] for s in stats]
            rows.append(
                {
                    "group": label,
                    "controller": controller,
                    "scenario": scenario,
                    "runs": len(stats),
                    "mean_approach_speed": mean(speeds),
                    "iqm_approach_speed": iqm,
                    "ci95_low": low,
                    "ci95_high": high,
                    "compliant_runs": sum(s["violating"] == 0 for s in stats),
                    "violating_episodes": sum(s["violating"] for s in stats),
                    "joined_fraction": sum(s["joined"] for s in stats)
                    / sum(s["episodes"] for s in stats),
                    "own_share": None if None in own else mean(own),
                    "worst_time_to_join": None if None in worst else max(worst),
                    "mean_wall_time": mean(walls) if walls else None,
                    "run_ids": " ".join(r.id for r in runs),
                }
            )
    return _shared_once(rows, len(groups))


LEARNED = ("rl", "grid", "supervised")
"""Controllers whose numbers come from the trained policy (``+safeguards`` forms too)."""


def is_learned(controller: str) -> bool:
    return controller.partition("+")[0] in LEARNED


def improvement_rows(groups: dict[str, list[Run]]) -> list[dict]:
    """Per group, scenario, learned controller and baseline: the probability that a run of
    the learned controller is faster than a run of the baseline, over every pair of runs (a
    run = one seed; rliable's unpaired definition), with its bootstrap interval."""
    rows = []
    for label, runs in groups.items():
        per_run = [run_means(r) for r in runs]
        keys = sorted(set().union(*per_run), key=lambda k: (k[1], k[0]))
        for learned, scenario in keys:
            if not is_learned(learned):
                continue
            x = [m[(learned, scenario)]["speed"] for m in per_run if (learned, scenario) in m]
            for baseline, other in keys:
                if other != scenario or is_learned(baseline):
                    continue
                y = [m[(baseline, scenario)]["speed"] for m in per_run if (baseline, other) in m]
                p, low, high = probability_of_improvement(x, y)
                rows.append(
                    {"group": label, "scenario": scenario, "controller": learned}
                    | {"baseline": baseline, "runs": len(x), "p": p, "low": low, "high": high}
                )
    return rows


def improvement_markdown(rows: list[dict]) -> list[str]:
    """compare.md's section: P(learned faster than baseline) [95 % CI] per row."""
    if not rows:
        return []
    out = [
        "",
        "## Probability of improvement",
        "",
        "P(a run of the learned controller is faster than a run of the baseline), over every "
        "pair of runs, ties counting half (rliable's definition; 0.5 = no difference, "
        "1 = every run faster than every baseline run).",
        "",
        "| group | scenario | controller | baseline | runs | P [95 % CI] |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        ci = "" if r["low"] is None else f" [{r['low']:.2f}, {r['high']:.2f}]"
        out.append(
            f"| {r['group']} | {r['scenario']} | {r['controller']} | {r['baseline']} | "
            f"{r['runs']} | {r['p']:.2f}{ci} |"
        )
    return out


def _percent(share: float | None) -> str:
    return "—" if share is None else f"{100 * share:.1f} %"


def per_run_markdown(groups: dict[str, list[Run]]) -> list[str]:
    """compare.md's section: every run's own numbers for each learned controller (so the
    seeds behind an IQM are all shown), approach speed and own-command share by scenario."""
    out = []
    for label, runs in groups.items():
        per_run = [(run.id, run_means(run)) for run in runs]
        keys = set().union(*(m for _, m in per_run))
        scenarios = sorted({s for c, s in keys})
        for controller in sorted({c for c, _ in keys if is_learned(c)}):
            if not out:
                out += ["", "## Per run", ""]
                out += ["Approach speed (m/s), own heading flown and episodes not joined;"]
                out += ["× = episodes that broke the direction constraint (not compliant)."]
            out += [
                "",
                f"| {label}: {controller} | " + " | ".join(scenarios) + " |",
                "|---|" + "---|" * len(scenarios),
            ]
            for run_id, means in per_run:
                cells = []
                for scenario in scenarios:
                    m = means.get((controller, scenario))
                    if m is None:
                        cells.append("—")
                        continue
                    broke = f"× {m['violating']} violating: " if m["violating"] else ""
                    late = m["episodes"] - m["joined"]
                    late = f", {late} not joined" if late else ""
                    cells.append(f"{broke}{m['speed']:.1f} ({_percent(m['own'])}{late})")
                out.append(f"| run {run_id} | " + " | ".join(cells) + " |")
    return out


ALL_GROUPS = "(every group)"
SAME = ("runs", "mean_approach_speed", "iqm_approach_speed", "ci95_low", "ci95_high")
SAME += ("compliant_runs", "violating_episodes", "joined_fraction", "worst_time_to_join")
SAME += ("own_share",)


def _shared_once(rows: list[dict], n_groups: int) -> list[dict]:
    """A (controller, scenario) whose numbers are the same in every group (a baseline
    flown on the same episodes by every run) becomes one row, group ``ALL_GROUPS``."""
    if n_groups < 2:
        return rows
    by_pair: dict[tuple, list[dict]] = {}
    for r in rows:
        by_pair.setdefault((r["controller"], r["scenario"]), []).append(r)
    out, done = [], set()
    for r in rows:
        pair = (r["controller"], r["scenario"])
        same = by_pair[pair]
        if len(same) == n_groups and len({tuple(s[k] for k in SAME) for s in same}) == 1:
            if pair not in done:
                done.add(pair)
                ids = " ".join(s["run_ids"] for s in same)
                out.append({**r, "group": ALL_GROUPS, "mean_wall_time": None, "run_ids": ids})
            continue
        out.append(r)
    return out


def markdown(
    rows: list[dict],
    keys: list[str],
    skipped: list[str],
    mismatch: list[str],
    improvements: list[dict] | None = None,
    per_run: list[str] | None = None,
) -> str:
    """``compare.md``: the grouping keys, an environment-mismatch warning, the table, the
    probability of improvement, every run's own numbers (``per_run_markdown``), the skips."""

    def num(v, digits=1):
        return "—" if v is None else f"{v:.{digits}f}"

    out = ["# Comparison", ""]
    out.append(f"Groups differ in: {', '.join(keys) if keys else 'nothing (one group)'}.")
    if mismatch:
        out += [
            "",
            f"**Warning: runs differ in environment parameters ({', '.join(mismatch)})"
            "; their numbers are not comparable.**",
        ]
    out += [
        "",
        "| group | controller | scenario | runs | approach speed (m/s): mean | IQM [95 % CI] | "
        "compliant runs | joined | own command flown | worst time to join (s) | wall time (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        ci = "" if r["ci95_low"] is None else f" [{r['ci95_low']:.1f}, {r['ci95_high']:.1f}]"
        out.append(
            f"| {r['group']} | {r['controller']} | {r['scenario']} | {r['runs']} | "
            f"{r['mean_approach_speed']:.1f} | {r['iqm_approach_speed']:.1f}{ci} | "
            f"{r['compliant_runs']}/{r['runs']} | "
            f"{100 * r['joined_fraction']:.1f} % | {_percent(r['own_share'])} | "
            f"{num(r['worst_time_to_join'], 0)} | "
            f"{num(r['mean_wall_time'], 0)} |"
        )
    few = sorted({r["group"] for r in rows if r["runs"] < MIN_SEEDS})
    if few:
        out += [
            "",
            f"Fewer than {MIN_SEEDS} runs (seeds) in: {', '.join(few)}. An interval from so "
            "few is no evidence that one variant beats another; run more seeds.",
        ]
    out += improvement_markdown(improvements or [])
    out += per_run or []
    if skipped:
        out += ["", "Skipped (not comparable):", *[f"- {s}" for s in skipped]]
    return "\n".join(out) + "\n"
