"""``rlctl reproduce``: every table of the paper, with our parameters and the shipped policy.

One batched evaluation of every controller the tables need on the five test scenarios,
one 2000-episode spawn-ahead run for the worst-case table, then ``paper.md``: our numbers
beside the paper's, the ratios to PROPORTIONAL (comparable across parameter sets), each
controller as a fraction of the ``reference`` (per episode, the best of the sampling MPC,
INTERCEPT and the laws), and whether our ordering agrees.
``quick=true`` (or ``--quick``) runs a few episodes per table, for CI.
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

from rlctl.analysis.discrete import discretize
from rlctl.evaluate.job import check_eval
from rlctl.evaluate.report import summarize
from rlctl.evaluate.runner import evaluate
from rlctl.output.atomic import atomic_write_text
from rlctl.output.console import say
from rlctl.policies.files import write_payload
from rlctl.record.plots import approach_speed_boxplot
from rlctl.schema.eval import EvalConfig
from rlctl.schema.reproduce import ReproduceConfig

PAPER = {
    "catch_up": {"rl": 54, "pursuit": 57, "proportional": 56},
    "spawn_ahead": {
        "rl": 117,
        "pursuit": None,
        "proportional": 68,
        "grid": 120,
        "grid+safeguards": 107,
        "random+safeguards": 61,
    },
    "full_trajectory": {"proportional": 77, "supervised": 85},
    "worst_case": {
        "grid": 186,
        "random+safeguards": 526,
        "grid+safeguards": 189,
        "proportional": 868,
    },
}
NAMES = {
    "rl": "CONT. RL",
    "grid": "DISCRETE RL",
    "grid+safeguards": "DISCRETE RL + safeguards",
    "random+safeguards": "RANDOM + safeguards",
    "supervised": "SUPERVISED RL",
    "proportional": "PROPORTIONAL",
    "proportional_paper": "PROPORTIONAL γ=0.01",
    "proportional+safeguards": "PROPORTIONAL + safeguards",
    "pursuit": "PURSUIT",
    "intercept": "INTERCEPT",
    "intercept_axis": "INTERCEPT (axis aim)",
    "optimal": "MPC",
    "reference": "reference (best known)",
}
BASELINES = [
    "proportional",
    "proportional_paper",
    "proportional+safeguards",
    "pursuit",
    "intercept",
]
TABLES = [
    ("Catch-up", "catch_up", ["rl", *BASELINES, "reference"]),
    ("Spawn ahead", "spawn_ahead", ["rl", *BASELINES, "reference"]),
    ("CONT. RL vs DISCRETE RL (spawn ahead)", "spawn_ahead", ["rl", "grid"]),
    (
        "Safeguards (spawn ahead)",
        "spawn_ahead",
        [
            "rl",
            "proportional",
            "grid",
            "grid+safeguards",
            "random+safeguards",
            "intercept",
            "reference",
        ],
    ),
    (
        "Generalization (full trajectory)",
        "full_trajectory",
        ["rl", "supervised", *BASELINES[:3], "intercept", "reference"],
    ),
    (
        "Tight turns (beyond the paper)",
        "turning",
        ["rl", "supervised", "grid+safeguards", *BASELINES[:3], "intercept", "reference"],
    ),
]
WHY = {
    ("pursuit", "catch_up"): "PROPORTIONAL runs at the gain tuned on `train` (γ = 0.3), "
    "which flies the catch-up at the physical limit (its lower bound / time to join is within "
    "1 % of the reference's); at the paper-style γ = 0.01 (column PROPORTIONAL γ=0.01) it "
    "is slower than PURSUIT, as the paper's PROPORTIONAL was.",
    ("supervised", "full_trajectory"): "against PROPORTIONAL at γ = 0.01 (its column) "
    "SUPERVISED RL is faster, as in the paper; PROPORTIONAL at the tuned γ = 0.3 is as fast "
    "or faster. The reference's column shows room above both: our RL zones do not take it.",
    ("random+safeguards", "spawn_ahead"): "our speed safeguard holds v_min while the drone "
    "is ahead, so random headings, cut to the compliant cone by the direction safeguard, "
    "become a weave at minimum speed, which is fast when ahead "
    "(experiments/results/attribution.md measures each rule off in turn).",
    ("grid+safeguards", "spawn_ahead"): "the paper put the safeguards on a network trained "
    "without them; ours is the heading-only policy trained with them (paper III.B.c), and it "
    "leans on them (experiments/results/explainability.md).",
}
"""Known reasons for our orderings that differ from the paper's, by (controller, scenario)."""

CONT_CONTROLLERS = ["rl", "grid", *BASELINES, "random+safeguards", "reference"]
"""From ``policy`` (full action) and its grid."""
SAFE_CONTROLLERS = ["grid", "supervised"]
"""From ``safeguarded_policy``'s grid: its ``grid`` is the paper's DISCRETE RL + safeguards."""
WORST = ["grid", "random+safeguards", "grid+safeguards", "proportional"]


def _speed(s: dict) -> str:
    if s is None:
        return "—"
    value = f"{s['mean_approach_speed']:.1f}"
    return value if s["compliant"] else f"× ({value})"


def _bound(s: dict) -> str:
    """Mean certified lower bound / time to join: 1.00 would be the physical limit."""
    share = s["mean_bound_share"]
    if share is None:
        return "—"
    return f"{share:.2f}" if s["compliant"] else f"× ({share:.2f})"


def _flown(s: dict) -> str:
    shares = s.get("flown_by")
    if not shares:
        return "—"
    return ", ".join(f"{NAMES.get(n, n)} {_share(k)}" for n, k in shares.items())


def _share(k: float) -> str:
    return f"{100 * k:.0f}" if k >= 0.005 else "<1"


def _paper(v) -> str:
    return "×" if v is None else str(v)


def speed_table(title, scenario, controllers, summary, n) -> list[str]:
    """Markdown lines of one speed table: ours, the paper's, ratios and ordering disagreements.

    ``summary`` is ``summarize``'s output, ``n`` the episodes per controller (for the heading).
    Compare the ratios to PROPORTIONAL, not the absolute speeds (m/s): the physics differ.
    """
    ours = summary[scenario]
    paper = PAPER.get(scenario, {})
    prop, opt = ours["proportional"]["mean_approach_speed"], ours.get("reference")
    lines = [
        f"### {title} ({n} episodes)",
        "",
        "| | " + " | ".join(NAMES[c] for c in controllers) + " |",
        "|---" * (len(controllers) + 1) + "|",
        "| ours (m/s) | " + " | ".join(_speed(ours[c]) for c in controllers) + " |",
        "| paper (m/s) | " + " | ".join(_paper(paper.get(c, "—")) for c in controllers) + " |",
        "| ours / PROPORTIONAL (γ tuned on train) | "
        + " | ".join(f"{ours[c]['mean_approach_speed'] / prop:.2f}" for c in controllers)
        + " |",
        "| paper / PROPORTIONAL | "
        + " | ".join(
            f"{paper[c] / paper['proportional']:.2f}"
            if isinstance(paper.get(c), int) and "proportional" in paper
            else "—"
            for c in controllers
        )
        + " |",
    ]
    if opt is not None:
        lines.append(
            "| ours / reference | "
            + " | ".join(
                f"{ours[c]['mean_approach_speed'] / opt['mean_approach_speed']:.2f}"
                for c in controllers
            )
            + " |"
        )
    lines.append(
        "| lower bound / time to join | " + " | ".join(_bound(ours[c]) for c in controllers) + " |"
    )
    if any(ours[c].get("flown_by") for c in controllers):  # the reference's members
        lines.append(
            "| flown by (% of episodes) | "
            + " | ".join(_flown(ours[c]) for c in controllers)
            + " |"
        )
    notes = []
    for c, ref in [(c, "proportional") for c in controllers] + [("grid+safeguards", "rl")]:
        if c == ref or c not in controllers or ref not in controllers:
            continue
        p, p_ref = paper.get(c), paper.get(ref)
        if not (isinstance(p, int) and isinstance(p_ref, int)):
            continue
        ours_wins = ours[c]["mean_approach_speed"] > ours[ref]["mean_approach_speed"]
        if ours_wins != (p > p_ref):
            notes.append(
                f"{NAMES[c]} is {'faster' if ours_wins else 'slower'} than {NAMES[ref]} here, "
                f"{'slower' if ours_wins else 'faster'} in the paper. Why: "
                + WHY.get((c, scenario), "not analysed yet.")
            )
    if not any(isinstance(paper.get(c), int) for c in controllers):
        verdict = ["Beyond the paper: it has no numbers to compare with."]
    else:
        verdict = [f"Disagreement with the paper: {n}" for n in notes] or [
            "Same ordering as the paper."
        ]
    lines += [""] + verdict + [""]
    return lines


def close_up_table(summary, rows, n) -> list[str]:
    """Markdown lines of the close-up table, every controller: joined within 5 m, worst
    time to join and worst final distance (m, read from the per-episode ``rows``)."""
    s = summary["close_up"]
    names = list(s)
    worst = {
        c: max(
            float(r["final_distance"])
            for r in rows
            if r["scenario"] == "close_up" and r["controller"] == c
        )
        for c in names
    }
    lines = [
        f"### Close-up precision ({n} episodes, ends at 5 m)",
        "",
        "| | " + " | ".join(NAMES[c] for c in names) + " |",
        "|---" * (len(names) + 1) + "|",
        "| joined within 5 m | "
        + " | ".join(f"{100 * s[c]['success_rate']:.1f} %" for c in names)
        + " |",
        "| worst-case time to join (s) | "
        + " | ".join(
            "—" if s[c]["worst_time_to_join"] is None else f"{s[c]['worst_time_to_join']:.0f}"
            for c in names
        )
        + " |",
        "| worst final distance (m) | " + " | ".join(f"{worst[c]:.1f}" for c in names) + " |",
        "| mean zigzags | " + " | ".join(f"{s[c]['mean_zigzags']:.1f}" for c in names) + " |",
        "",
        "Paper: CONT. RL oscillates within ~50 m, PURSUIT reaches 5 m, PROPORTIONAL 2 m.",
        "",
    ]
    return lines


def worst_table(summary, n) -> list[str]:
    """Markdown lines of the spawn-ahead worst-case time to join (s), beside the paper's.

    ``—`` marks a controller that failed to join in some episode (no worst case then).
    """
    s = summary["spawn_ahead"]
    worst = [s[c]["worst_time_to_join"] for c in WORST]
    return [
        f"### Worst-case time to join, spawn ahead ({n} episodes)",
        "",
        "| | " + " | ".join(NAMES[c] for c in WORST) + " |",
        "|---" * 5 + "|",
        "| ours (s) | " + " | ".join("—" if w is None else f"{w:.0f}" for w in worst) + " |",
        "| paper (s) | " + " | ".join(str(PAPER["worst_case"][c]) for c in WORST) + " |",
        "| ours / PROPORTIONAL (γ tuned on train) | "
        + " | ".join(
            "—" if w is None or worst[-1] is None else f"{w / worst[-1]:.2f}" for w in worst
        )
        + " |",
        "| paper / PROPORTIONAL | "
        + " | ".join(f"{PAPER['worst_case'][c] / 868:.2f}" for c in WORST)
        + " |",
        "",
    ]


def run_reproduce(cfg: ReproduceConfig, run_dir: Path) -> Path:
    """Discretize both policies, run every table's controllers, write ``paper.md``."""
    start = time.perf_counter()
    run_dir.mkdir(parents=True, exist_ok=True)
    if cfg.quick:
        cfg = replace(
            cfg,
            episodes=min(cfg.episodes, 8),
            worst_case_episodes=16,
            optimal=replace(cfg.optimal, candidates=8, horizon=10),
        )
    grids = {}
    for key, policy in (("cont", cfg.policy), ("safe", cfg.safeguarded_policy)):
        grids[key] = run_dir / f"grid_{key}.pt"
        write_payload(grids[key], discretize(Path(policy), cfg.discretization))
    base = EvalConfig(**{f: getattr(cfg, f) for f in EvalConfig.__dataclass_fields__})
    base = replace(
        base,
        record=replace(cfg.record, episodes=0),
        scenarios=["catch_up", "close_up", "spawn_ahead", "full_trajectory", "turning"],
    )

    def run(controllers, grid, policy=None, **changes):
        ecfg = replace(base, controllers=controllers, grid=str(grid), policy=policy, **changes)
        out, _ = evaluate(check_eval(ecfg))
        return out

    def as_safeguarded(out):  # the safeguarded policy's own grid is DISCRETE RL + safeguards
        return [
            {**r, "controller": "grid+safeguards", "flown_by": "grid+safeguards"}
            if r["controller"] == "grid"
            else r
            for r in out
        ]

    rows = run(CONT_CONTROLLERS, grids["cont"], cfg.policy)
    rows += as_safeguarded(run(SAFE_CONTROLLERS, grids["safe"]))
    worst = {"scenarios": ["spawn_ahead"], "episodes": cfg.worst_case_episodes}
    worst_rows = run(["grid", "random+safeguards", "proportional"], grids["cont"], **worst)
    worst_rows += as_safeguarded(run(["grid"], grids["safe"], **worst))
    summary = summarize(rows)
    lines = [
        "# The paper's tables, reproduced with our parameters",
        "",
        f"`rlctl reproduce{' quick=true' if cfg.quick else ''}` (seed {cfg.seed}; CONT. RL "
        f"= `{cfg.policy}`, DISCRETE RL = its grid {cfg.discretization.shape}; DISCRETE RL "
        f"+ safeguards = the grid of `{cfg.safeguarded_policy}` (trained with the "
        f"safeguards, heading only); SUPERVISED RL = map `{cfg.supervisor.name}` over that "
        "grid with both safeguards). Absolute "
        "speeds depend on physical parameters the paper does not publish: compare the "
        "ratios. × = the direction constraint broke in at least one episode. The reference "
        "keeps, per episode, the fastest compliant flight of its members (its flown-by row): "
        "an achievable time; the lower bound row is the certified side (1.00 = the limit).",
        "",
    ]
    for title, scenario, controllers in TABLES:
        lines += speed_table(title, scenario, controllers, summary, cfg.episodes)
        if scenario == "catch_up":
            lines += close_up_table(summary, rows, cfg.episodes)
    lines += worst_table(summarize(worst_rows), cfg.worst_case_episodes)
    lines.append(f"Wall clock: {time.perf_counter() - start:.0f} s.")
    default = Path("experiments/results")
    out = Path(cfg.out) if cfg.out else (default if default.is_dir() and not cfg.quick else run_dir)
    atomic_write_text(out / "paper.md", "\n".join(lines) + "\n")
    approach_speed_boxplot(out / "paper_boxplots.png", rows)
    say("\n".join(lines))
    say(f"written: {out / 'paper.md'}")
    return out / "paper.md"
