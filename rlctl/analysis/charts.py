"""PNG charts of the local analysis (paper Fig. 7 and 8), one figure per heading slice.

Left: heat map of the chosen speed. Middle: arrow field of the chosen heading (grey: the
drone's own heading, coloured: the command), flagged cells marked. Right: the command's
closing speed as a share of the best one that can be sustained from that position (the
relaxed problem's distance / earliest join), so an operator sees where the policy leaves
speed on the table. An instant's bound (v_max abeam) cannot be kept, so it would
understate every pace that can. The set position is at [0, 0]; the swarm flies to +x.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import torch
from matplotlib.colors import ListedColormap

from rlctl.analysis.consistency import CHECKS, GridAnalysis, against_swarm, sustained_share
from rlctl.output.figures import plt, save_figure
from rlctl.sim.scenario import ScenarioSpec

MARKERS = {"symmetry": "s", "discontinuity": "D", "goal_progress": "o", "direction": "X"}
COLOURS = {"symmetry": "tab:orange", "discontinuity": "tab:purple", "goal_progress": "tab:red"}
COLOURS["direction"] = "black"
ARROWS_PER_AXIS = 21
ABOVE_SUSTAINABLE = "tab:blue"
"""Closing-share colour above 1: faster than the best pace that lasts."""
AGAINST_SWARM = "magenta"
"""Arrow colour of a command beyond +-90 deg: against the swarm, not a saturated +-90."""


def heading_colours():
    """Diverging colours over the compliant cone [-90, 90] deg, ``AGAINST_SWARM`` beyond."""
    cmap = plt.get_cmap("coolwarm").copy()
    cmap.set_over(AGAINST_SWARM)
    cmap.set_under(AGAINST_SWARM)
    return cmap


def share_colours():
    """Red (opening) to green (the best pace that lasts); blue above it: faster than can
    be kept, for a while (a weave's leg, abeam at v_max)."""
    cmap = plt.get_cmap("RdYlGn").copy()
    cmap.set_over(ABOVE_SUSTAINABLE)
    cmap.set_bad("0.5")  # the set position's own cell: no direction to close along
    return cmap


def slice_figure(
    path: Path, analysis: GridAnalysis, k: int, title: str, domain: ScenarioSpec | None = None
) -> None:
    """Write the three panels of heading slice ``k`` (index on the grid's theta axis) to ``path``.

    Axes are in km (drone minus set position, swarm frame); ``title`` opens the figure title;
    ``domain``: the training scenario, whose spawn box is drawn dashed on every panel.
    """
    a, lim = analysis, analysis.limits
    x, y, theta = (t.numpy() / s for t, s in zip(a.spec.axes(), (1000, 1000, 1), strict=True))
    extent = [x[0] - a.spec.dx / 2000, x[-1] + a.spec.dx / 2000]
    extent += [y[0] - a.spec.dy / 2000, y[-1] + a.spec.dy / 2000]
    speed = a.speed[:, :, k].numpy().T
    fig, axes = plt.subplots(1, 3, figsize=(18, 6), constrained_layout=True)
    im = axes[0].imshow(
        speed, origin="lower", extent=extent, cmap="viridis", vmin=lim.v_min, vmax=lim.v_max
    )
    fig.colorbar(im, ax=axes[0], label="chosen speed (m/s)")
    axes[0].set_title("speed")

    gx, gy = np.meshgrid(x, y, indexing="ij")
    own = theta[k]
    chosen = a.heading[:, :, k].numpy()
    ax = axes[1]
    for name in CHECKS:
        mask = a.flags.get(name)
        if mask is not None and bool(mask[:, :, k].any()):
            sel = mask[:, :, k].numpy()
            ax.scatter(
                gx[sel],
                gy[sel],
                marker=MARKERS[name],
                color=COLOURS[name],
                alpha=0.25,
                s=18,
                linewidths=0,
                label=f"{name} ({int(sel.sum())} cells)",
            )
    _draw_overrides(axes[0], ax, a, k, (gx, gy))
    stride = max(1, round(max(len(x), len(y)) / ARROWS_PER_AXIS))
    sub = (slice(None, None, stride), slice(None, None, stride))
    length = 0.8 * stride * min(a.spec.dx, a.spec.dy) / 1000
    ux, uy = np.full_like(gx, math.cos(own)), np.full_like(gy, math.sin(own))
    arrows = dict(angles="xy", scale_units="xy", scale=1 / length, pivot="tail")
    ax.quiver(gx[sub], gy[sub], ux[sub], uy[sub], color="0.65", width=0.004, **arrows)
    field = ax.quiver(
        gx[sub],
        gy[sub],
        np.cos(chosen)[sub],
        np.sin(chosen)[sub],
        np.degrees(chosen)[sub],
        cmap=heading_colours(),
        clim=(-90, 90),
        width=0.004,
        **arrows,
    )
    label = f"chosen heading vs the swarm (deg; {AGAINST_SWARM}: beyond 90, against it)"
    bar = fig.colorbar(field, ax=ax, extend="both", label=label)
    bar.set_ticks([-90, -45, 0, 45, 90])
    ax.plot([0], [0], "k*", markersize=12, label="set position")
    ax.set_aspect("equal")
    ax.set_xlim(extent[:2])
    ax.set_ylim(extent[2:])
    ax.set_title("heading (grey: drone, colour: chosen)")

    _draw_share(fig, axes[2], a, k, extent)
    for axis in axes:
        axis.set_xlabel("x: drone - set position, along swarm (km)")
        axis.set_ylabel("y (km)")
        if domain is not None:
            _draw_domain(axis, domain)
    # below the arrows, not over them
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=3, fontsize=8)
    fig.suptitle(f"{title}: drone heading {math.degrees(own):+.0f} deg relative to the swarm")
    save_figure(fig, path, dpi=110)


def _draw_share(fig, ax, a: GridAnalysis, k: int, extent: list[float]) -> None:
    """The command's closing speed / the best sustainable one; a command against the
    swarm in magenta, as in the arrows: not compliant, whatever it closes."""
    share = sustained_share(a)[:, :, k].numpy().T
    im = ax.imshow(share, origin="lower", extent=extent, cmap=share_colours(), vmin=-1, vmax=1)
    label = "closing / best sustainable (blue > 1, magenta: against)"
    fig.colorbar(im, ax=ax, extend="max", label=label)
    against = against_swarm(a)[:, :, k].numpy().T
    if against.any():
        mask = np.where(against, 1.0, np.nan)
        solid = ListedColormap([AGAINST_SWARM])
        ax.imshow(mask, origin="lower", extent=extent, cmap=solid, vmin=0, vmax=1)
    ax.set_title("share of the best sustainable closing speed")


def _draw_overrides(speed_axis, heading_axis, a: GridAnalysis, k: int, grid) -> None:
    """Mark the cells of slice ``k`` where a safeguard, not the policy, set the heading
    (black dots on the arrow field) or the speed (white dots on the speed map)."""
    gx, gy = grid
    heading_override = _override_cells(a, ("direction", "convergence"), k)
    if heading_override is not None:  # the operator must not read PROPORTIONAL as the network
        heading_axis.scatter(
            gx[heading_override],
            gy[heading_override],
            marker="o",
            color="black",
            s=14,
            linewidths=0,
            label=f"safeguard flew PROPORTIONAL's heading ({int(heading_override.sum())} cells)",
        )
    speed_override = _override_cells(a, ("speed",), k)
    if speed_override is not None:
        speed_axis.scatter(
            gx[speed_override], gy[speed_override], marker=".", color="white", s=4, linewidths=0
        )
        n = int(speed_override.sum())
        speed_axis.set_title(f"speed (dots: the speed safeguard's, {n} cells)")


def _override_cells(analysis: GridAnalysis, rules: tuple[str, ...], k: int):
    """Cells ``[Nx, Ny]`` of slice ``k`` where any of ``rules`` overrode (None: none did)."""
    masks = [analysis.overrides[r][:, :, k] for r in rules if r in analysis.overrides]
    if not masks or not bool(torch.stack(masks).any()):
        return None
    return torch.stack(masks).any(0).numpy()


def _draw_domain(axis, domain: ScenarioSpec) -> None:
    """The training spawn box (along x +-lateral, km): outside it the policy extrapolates."""
    x0, x1 = (v / 1000 for v in domain.along)
    y1 = max(abs(v) for v in domain.lateral) / 1000
    axis.plot(
        [x0, x1, x1, x0, x0],
        [-y1, -y1, y1, y1, -y1],
        color="black",
        linestyle="--",
        linewidth=1,
        label="training spawn box",
    )
