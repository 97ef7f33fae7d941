"""The certificate: JSON and markdown summaries, PNG maps per heading slice, a rerun file.

Fractions are of cells (all cells have the same volume); ``proven_volume`` is the share of
the applicable volume covered by proven boxes, which also counts proven parts of cells left
unknown as a whole.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
import torch

from rlctl.output.figures import plt, save_figure
from rlctl.output.recording import open_recording
from rlctl.schema.certify import (
    NOT_APPLICABLE,
    PROVEN,
    REFUTED,
    STATUS_COLORS,
    STATUS_NAMES,
    UNKNOWN,
    verdict_rgb,
)
from rlctl.schema.grid import GridSpec

REQUIREMENTS = {
    "direction": "network heading inside the compliant cone",
    "direction_safeguarded": "heading after the safeguards inside the compliant cone",
    "speed": "ahead: slower than the swarm; behind: faster (full action)",
    "continuity": "command within the tolerance of the cell centre's",
    "progress": "closes on the set position beyond min_distance",
    "grid_progress": "so does the grid's command (the centre's) flown across the cell",
    "symmetry": "mirrored situation gets the mirrored command",
}


def _counts(status: torch.Tensor, mask: torch.Tensor) -> dict[str, float]:
    """Fractions of the cells in ``mask`` per status (0 everywhere for an empty mask)."""
    sel = status[mask]
    total = max(1, int(sel.numel()))
    return {STATUS_NAMES[k]: int((sel == k).sum()) / total for k in STATUS_NAMES}


def property_summary(verdicts, inside, centre_flags, replay, centres, limit: int = 10) -> dict:
    """JSON-ready numbers of one property (see the module docstring)."""
    status = verdicts.status
    applicable = status != NOT_APPLICABLE
    refuted = status == REFUTED
    order = torch.argsort(verdicts.worst_margin.masked_fill(~refuted, -math.inf), descending=True)
    examples = [
        {
            "x": round(float(verdicts.counterexample[i, 0]), 1),
            "y": round(float(verdicts.counterexample[i, 1]), 1),
            "theta_deg": round(math.degrees(float(verdicts.counterexample[i, 2])), 3),
            "cell_centre": [round(float(c), 3) for c in centres[i, :2]]
            + [round(math.degrees(float(centres[i, 2])), 3)],
            "margin": round(float(verdicts.worst_margin[i]), 4),
            "replayed_margin": round(float(replay["margins"][int(i)]), 4),
        }
        for i in order[: min(limit, int(refuted.sum()))].tolist()
    ]
    return {
        "cells": int(status.numel()),
        "applicable": int(applicable.sum()),
        "counts": {STATUS_NAMES[k]: int((status == k).sum()) for k in STATUS_NAMES},
        "inside_training_domain": _counts(status, inside & applicable),
        "outside_training_domain": _counts(status, ~inside & applicable),
        "proven_volume": float(verdicts.proven_volume[applicable].mean())
        if applicable.any()
        else None,
        "boxes_bounded": verdicts.boxes,
        "seconds": round(verdicts.seconds, 2),
        "flagged_at_cell_centre": None if centre_flags is None else int(centre_flags.sum()),
        "refuted_only_between_centres": None
        if centre_flags is None
        else int((refuted & ~centre_flags).sum()),
        "proven_but_flagged_at_centre": None
        if centre_flags is None
        else int((status.eq(PROVEN) & centre_flags).sum()),
        "counterexamples_replayed": replay["confirmed"],
        "counterexamples_not_reproduced": replay["not_reproduced"],
        "worst_counterexamples": examples,
    }


def share(mask: torch.Tensor) -> float | None:
    """Mean of a mask or tensor as a float, None when empty (JSON has no NaN)."""
    return float(mask.double().mean()) if mask.numel() else None


def reach_summary(horizon, dynamics, inside, spec, seconds) -> dict:
    """The horizon proven per cell, beside what the turn-rate limit alone proves."""

    def part(mask):
        if not mask.any():
            return None
        return {
            "mean_horizon": share(horizon[mask]),
            "mean_dynamics_only": share(dynamics[mask]),
            "full_horizon": share(horizon[mask] == spec.steps),
            "beyond_dynamics": share(horizon[mask] > dynamics[mask]),
        }

    return {
        "steps": spec.steps,
        "split": spec.split,
        "seconds": round(seconds, 2),
        "inside_training_domain": part(inside),
        "outside_training_domain": part(~inside),
    }


def certificate_markdown(report: dict) -> str:
    """``certificate.md``: the verdict table, the comparison with centre sampling, examples."""
    lines = [f"# Certificate: {report['subject']}", ""]
    grid, refine = report["grid"], report["refine"]
    lines += [
        f"Grid {report['grid_shape']} ({grid['dx']:g} m x {grid['dy']:g} m x "
        f"{grid['dtheta']:g} deg cells, |x| <= {grid['x_max']:g} m, "
        f"|y| <= {grid['y_max']:g} m); bisection depth <= "
        f"{refine['max_depth']}, <= {refine['max_boxes']} boxes per round, "
        f"{refine['attack_steps']} attack steps. The extracted network matches the actor to "
        f"{report['network_error']:.1e}. Commands as in a straight swarm; `network` = the "
        "network's own heading (and speed, or the speed safeguard's law for a heading-only "
        "policy), `safeguarded` = the whole action path.",
        "",
        "| property | requirement | inside the training domain (spawn box and headings): "
        "proven / refuted / unknown | "
        "outside: proven / refuted / unknown | n/a cells | proven volume | seconds |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, r in report["properties"].items():
        cells = []
        for part in ("inside_training_domain", "outside_training_domain"):
            c = r[part]
            cells.append(f"{c['proven']:.1%} / {c['refuted']:.1%} / {c['unknown']:.1%}")
        vol = "-" if r["proven_volume"] is None else f"{r['proven_volume']:.1%}"
        lines.append(
            f"| {name} | {REQUIREMENTS[name]} | {cells[0]} | {cells[1]} | "
            f"{r['counts']['n/a']} | {vol} | {r['seconds']:.1f} |"
        )
    lines += [
        "",
        "## What a check at the grid points sees",
        "",
        "A check at the cell centres (the method of `rlctl analyze` and of the grid "
        "verification) sees the first column; the certificate also covers everything between "
        "them. Continuity has no centre analogue (a centre cannot differ from itself).",
        "",
        "| property | flagged at cell centres | refuted only between centres | proven yet "
        "flagged (must be 0) | counterexamples replayed in the controller / not reproduced |",
        "|---|---|---|---|---|",
    ]
    for name, r in report["properties"].items():
        centre = [
            "-" if r[k] is None else str(r[k])
            for k in (
                "flagged_at_cell_centre",
                "refuted_only_between_centres",
                "proven_but_flagged_at_centre",
            )
        ]
        lines.append(
            f"| {name} | {' | '.join(centre)} | {r['counterexamples_replayed']} / "
            f"{r['counterexamples_not_reproduced']} |"
        )
    lines += _trust_lines(report["trust_map"]) + _reach_lines(report.get("reach"))
    lines += [
        "",
        "## Worst counterexamples (x m, y m, heading deg; margin = excess, deg or m/s)",
        "",
    ]
    for name, r in report["properties"].items():
        for ex in r["worst_counterexamples"][:3]:
            lines.append(
                f"- {name}: ({ex['x']:.0f}, {ex['y']:.0f}, {ex['theta_deg']:+.1f}) margin "
                f"{ex['margin']:.2f}, replayed {ex['replayed_margin']:.2f}"
            )
    return "\n".join(lines) + "\n"


def _trust_lines(trust: dict) -> list[str]:
    shares = [
        "-" if trust[k] is None else f"{trust[k]:.1%}"
        for k in ("inside_training_domain", "outside_training_domain")
    ]
    return [
        "",
        f"`trust_map.pt` (for `supervisor.trust_map`): a cell is trusted where "
        f"{', '.join(trust['properties'])} are all proven (or n/a): {shares[0]} of the cells "
        f"inside the training domain, {shares[1]} outside.",
    ]


def _reach_lines(reach: dict | None) -> list[str]:
    if not reach:
        return []
    lines = [
        "",
        f"## Closed loop: control steps proven free of direction violations (<= {reach['steps']})",
        "",
        "From each cell at any speed, the network path and the sub-stepped dynamics "
        f"(interval reachability, {reach['split']} halving(s) of each cell, "
        f"{reach['seconds']:.0f} s). `dynamics only`: what the turn-rate limit alone "
        "proves, whatever the command.",
        "",
        "| cells | mean horizon | dynamics only | full horizon | beyond dynamics only |",
        "|---|---|---|---|---|",
    ]
    for part in ("inside_training_domain", "outside_training_domain"):
        r = reach[part]
        if r is not None:
            lines.append(
                f"| {part.replace('_', ' ')} | {r['mean_horizon']:.2f} | "
                f"{r['mean_dynamics_only']:.2f} | {r['full_horizon']:.1%} | "
                f"{r['beyond_dynamics']:.1%} |"
            )
    return lines


def _extent(spec: GridSpec) -> list[float]:
    """imshow extent of the grid's cells (km)."""
    nx, ny = spec.half_counts
    return [
        (-nx - 0.5) * spec.dx / 1000,
        (nx + 0.5) * spec.dx / 1000,
        (-ny - 0.5) * spec.dy / 1000,
        (ny + 0.5) * spec.dy / 1000,
    ]


def _draw_domain(ax, domain, style: str = "k--") -> None:
    """The training spawn box (either side), dashed, with axis labels in km."""
    lateral = max(abs(v) for v in domain.lateral) / 1000
    x0, x1 = (v / 1000 for v in domain.along)
    ax.plot([x0, x1, x1, x0, x0], [-lateral, -lateral, lateral, lateral, -lateral], style, lw=0.8)
    ax.set_xlabel("x, ahead of the set position (km)")
    ax.set_ylabel("y, left of it (km)")


def _status_image(status: torch.Tensor, spec: GridSpec, k: int) -> np.ndarray:
    """Slice k as an RGB image: rows +y (top) to -y, columns -x to +x."""
    return verdict_rgb(status.reshape(spec.shape)[:, :, k].numpy()[:, ::-1].T)


def slice_map(path: Path, statuses: dict, spec: GridSpec, k: int, domain, title: str) -> None:
    """One panel per property: proven green, refuted red, unknown grey, n/a white (km)."""
    names = list(statuses)
    cols = min(3, len(names))
    rows = math.ceil(len(names) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 4.0 * rows + 0.6), squeeze=False)
    for ax, name in zip(axes.flat, names, strict=False):
        image = _status_image(statuses[name], spec, k)
        ax.imshow(image, extent=_extent(spec), interpolation="nearest")
        _draw_domain(ax, domain)
        ax.plot(0, 0, "k+", ms=8)
        ax.set_title(name, fontsize=10)
    for ax in list(axes.flat)[len(names) :]:
        ax.axis("off")
    handles = [
        plt.Rectangle((0, 0), 1, 1, color=np.array(STATUS_COLORS[s]) / 255, ec="k", lw=0.3)
        for s in (PROVEN, REFUTED, UNKNOWN, NOT_APPLICABLE)
    ]
    labels = ["proven", "refuted", "unknown", "n/a", "training domain (dashed)"]
    handles.append(plt.Line2D([], [], color="k", ls="--"))
    fig.legend(handles, labels, loc="lower center", ncol=5, frameon=False)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout(rect=(0, 0.05, 1, 0.96))
    save_figure(fig, path, dpi=110)


def write_certificate_recording(path: Path, statuses: dict, spec: GridSpec, run_id: str, md: str):
    """``certificate.rrd``: one image per property and heading slice, timeline ``heading_deg``."""
    views = [rrb.Spatial2DView(name=name, origin=f"/certificate/{name}") for name in statuses]
    blueprint = rrb.Blueprint(
        rrb.Horizontal(
            rrb.Grid(*views),
            rrb.TextDocumentView(name="certificate", origin="/certificate/report"),
            column_shares=[3, 1],
        ),
        rrb.TimePanel(timeline="heading_deg"),
        collapse_panels=False,
    )
    _, _, theta = spec.axes(torch.float64)
    with open_recording(path, run_id, blueprint) as rec:
        rec.log("/certificate/report", rr.TextDocument(md, media_type="text/markdown"), static=True)
        for k, own in enumerate(theta.tolist()):
            rec.set_time("heading_deg", sequence=round(math.degrees(own)))
            for name, status in statuses.items():
                rec.log(f"/certificate/{name}", rr.Image(_status_image(status, spec, k)))


def reach_map(path: Path, horizon: torch.Tensor, spec: GridSpec, k: int, domain, title: str):
    """The proven closed-loop horizon (steps) of heading slice ``k``, in km."""
    grid = horizon.reshape(spec.shape)[:, :, k].numpy()[:, ::-1].T
    fig, ax = plt.subplots(figsize=(5.6, 4.6))
    image = ax.imshow(grid, extent=_extent(spec), interpolation="nearest", cmap="viridis", vmin=0)
    fig.colorbar(image, ax=ax, label="control steps proven compliant")
    _draw_domain(ax, domain, "w--")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
