"""``analysis.rrd``: the local analysis in the rerun viewer, one heading slice per time step.

Layout (timeline ``heading_deg``, as in ``certificate.rrd``: each slice at its drone
heading relative to the swarm in whole degrees, so scrubbing reads -180 ... 175):

- ``/analysis/maps/speed/image`` - chosen speed, a ``DepthImage`` (m/s, Viridis over
  [v_min, v_max]: hovering a cell reads its value);
- ``/analysis/maps/sustained_closing/image`` - best sustainable closing speed (static, m/s);
- ``/analysis/maps/closing_share/image`` - command closing speed / sustainable, an RGB ``Image``
  coloured as on the PNG charts (red -1 ... green +1);
- every map and certificate image sits on the grid in km, north up (a static transform:
  pixel -> cell centre), as the heading field does;
- ``/analysis/field/drone`` (grey) and ``/analysis/field/chosen`` ``Arrows2D`` in km, set
  position ``/analysis/field/set_position``; ``/analysis/field/flags/<check>`` boxes around
  the cells each consistency check flags; ``/analysis/field/overrides`` points on the cells
  where a safeguard flew PROPORTIONAL's heading instead of the policy's (safeguarded
  controllers);
- ``/analysis/certificate/<property>`` - with ``certificate=``, the verdicts of
  ``rlctl certify`` on the slice (proven green, refuted red, unknown grey, n/a white);
- ``/analysis/slice`` - the slice's heading as text; ``/analysis/report`` - consistency.md.

Image rows run from +y (top) to -y, columns from -x to +x, as on the PNG charts.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from matplotlib.colors import to_rgb

from rlctl.analysis.charts import AGAINST_SWARM, share_colours
from rlctl.analysis.consistency import CHECKS, GridAnalysis, against_swarm, sustained_share
from rlctl.output.figures import plt
from rlctl.output.recording import NORTH_UP, open_recording
from rlctl.schema.certify import verdict_rgb

FLAG_COLORS = {
    "symmetry": (255, 140, 0),
    "discontinuity": (148, 0, 211),
    "goal_progress": (220, 20, 60),
    "direction": (0, 0, 0),
}
TIMELINE = "heading_deg"
MAPS = {
    "speed": "chosen speed (m/s)",
    "closing_share": "share of the sustainable closing (blue: above)",
    "sustained_closing": "sustainable closing speed (m/s)",
}


def _place_in_km(rec, path: str, spec) -> None:
    """Static: ``path`` north up, and the pixels of ``path/image`` on the grid's cell
    centres in km (pixel (u, v) -> x = (u - nx) dx, y = (ny - v) dy)."""
    nx, ny = spec.half_counts
    dx, dy = spec.dx / 1000, spec.dy / 1000
    rec.log(path, NORTH_UP, static=True)
    corner = [-(nx + 0.5) * dx, (ny + 0.5) * dy, 0.0]
    rec.log(f"{path}/image", rr.Transform3D(translation=corner, scale=[dx, -dy, 1.0]), static=True)


def _share_rgb(share: np.ndarray, against: np.ndarray) -> np.ndarray:
    """Closing share as RGB in the PNG charts' colours (over 1: their blue; a command
    against the swarm: their magenta, whatever it closes; NaN: grey)."""
    rgb = share_colours()(plt.Normalize(-1, 1)(np.nan_to_num(share, nan=0.0)))[..., :3]
    rgb[np.isnan(share)] = 0.5
    rgb[against] = to_rgb(AGAINST_SWARM)
    return (255 * rgb).astype(np.uint8)


def _image(values) -> np.ndarray:
    """[Nx, Ny] -> rows +y..-y, columns -x..+x."""
    return np.ascontiguousarray(np.asarray(values)[:, ::-1].T)


def _north_up_view(name: str, path: str) -> rrb.Spatial2DView:
    """A 2D view of ``path``'s entities in the frame of ``/analysis``: a view draws in its
    origin's own frame, so the north-up mirror logged at ``path`` applies only from above."""
    return rrb.Spatial2DView(name=name, origin="/analysis", contents=[f"+ {path}/**"])


def analysis_blueprint(certified: list[str] = ()) -> rrb.Blueprint:
    """Heading field on the left, the maps in the middle (and the certificate's verdicts in
    tabs, when given), the report on the right."""
    maps = [
        _north_up_view(f"{title} (km, north up)", f"/analysis/maps/{name}")
        for name, title in MAPS.items()
    ]
    if certified:
        views = [_north_up_view(f"certified: {n}", f"/analysis/certificate/{n}") for n in certified]
        maps.append(rrb.Tabs(*views))
    return rrb.Blueprint(
        rrb.Horizontal(
            _north_up_view("heading field (km, north up)", "/analysis/field"),
            rrb.Vertical(*maps),
            rrb.TextDocumentView(name="consistency", origin="/analysis/report"),
            column_shares=[3, 2, 2],
        ),
        rrb.TimePanel(timeline=TIMELINE),
        collapse_panels=False,
    )


def _verdict_image(status: np.ndarray) -> np.ndarray:
    """One slice of verdicts ``[Nx, Ny]`` as RGB, oriented like the tensor maps."""
    return verdict_rgb(_image(status))


def _log_static(rec, a: GridAnalysis, report_md: str) -> None:
    rec.log("/analysis/report", rr.TextDocument(report_md, media_type="text/markdown"), static=True)
    rec.log("/analysis/field", NORTH_UP, static=True)
    rec.log(
        "/analysis/field/set_position",
        rr.Points2D([[0.0, 0.0]], radii=0.3, colors=(0, 0, 0), labels=["set position"]),
        static=True,
    )
    for name in MAPS:
        _place_in_km(rec, f"/analysis/maps/{name}", a.spec)
    best = _image(a.sustained_closing.numpy()).astype(np.float32)
    best_range = (float(best.min()), float(best.max()))
    depth = rr.DepthImage(best, meter=1.0, colormap="Viridis", depth_range=best_range)
    rec.log("/analysis/maps/sustained_closing/image", depth, static=True)


def _log_slice(rec, a: GridAnalysis, k: int, own: float, share: np.ndarray, geometry) -> None:
    """Heading slice ``k`` (drone heading ``own``): maps, arrows and flagged cells."""
    origins, length, half = geometry
    rec.set_time(TIMELINE, sequence=round(math.degrees(own)))
    rec.log(
        "/analysis/slice",
        rr.TextLog(f"drone heading {math.degrees(own):+.1f} deg relative to the swarm"),
    )
    speed = _image(a.speed[:, :, k].numpy()).astype(np.float32)
    range_ = (a.limits.v_min, a.limits.v_max)
    depth = rr.DepthImage(speed, meter=1.0, colormap="Viridis", depth_range=range_)
    rec.log("/analysis/maps/speed/image", depth)
    against = _image(against_swarm(a)[:, :, k].numpy())
    image = _share_rgb(_image(share[:, :, k]), against)
    rec.log("/analysis/maps/closing_share/image", rr.Image(image))
    own_vec = np.tile([math.cos(own) * length, math.sin(own) * length], (len(origins), 1))
    rec.log(
        "/analysis/field/drone",
        rr.Arrows2D(origins=origins, vectors=own_vec.astype(np.float32), colors=(160, 160, 160)),
    )
    chosen = a.heading[:, :, k].numpy().ravel()
    vec = length * np.stack((np.cos(chosen), np.sin(chosen)), -1)
    colors = np.where((chosen >= 0)[:, None], [[30, 90, 220]], [[220, 60, 40]])
    rec.log(
        "/analysis/field/chosen",
        rr.Arrows2D(origins=origins, vectors=vec.astype(np.float32), colors=colors),
    )
    heading_rules = [
        a.overrides[r][:, :, k] for r in ("direction", "convergence") if r in a.overrides
    ]
    if heading_rules:  # who flew the cell: not the network
        sel = np.logical_or.reduce([m.numpy().ravel() for m in heading_rules])
        rec.log(
            "/analysis/field/overrides",
            rr.Points2D(origins[sel], radii=half[0] / 3, colors=(20, 20, 20), labels="safeguard"),
        )
    for name in CHECKS:
        sel = a.flags[name][:, :, k].numpy().ravel() if name in a.flags else None
        centers = origins[sel] if sel is not None else origins[:0]
        rec.log(
            f"/analysis/field/flags/{name}",
            rr.Boxes2D(
                centers=centers,
                half_sizes=np.tile(half, (len(centers), 1)),
                colors=FLAG_COLORS[name],
                labels=[name] * len(centers),
            ),
        )


def write_analysis_recording(
    path: Path, analysis: GridAnalysis, *, run_id: str, report_md: str, certificate=None
) -> None:
    """Write ``analysis.rrd``: the static maps, then one time step per heading slice.

    ``certificate``: verdicts ``{property: int8 [Nx, Ny, Nt]}`` of ``rlctl certify``.
    """
    certificate = certificate or {}
    a = analysis
    x, y, theta = (t.numpy() for t in a.spec.axes())
    gx, gy = np.meshgrid(x / 1000, y / 1000, indexing="ij")
    origins = np.stack((gx.ravel(), gy.ravel()), -1).astype(np.float32)
    length = 0.45 * min(a.spec.dx, a.spec.dy) / 1000
    half = np.array([a.spec.dx, a.spec.dy], dtype=np.float32) / 2000
    share = sustained_share(a).numpy()
    with open_recording(path, run_id, analysis_blueprint(list(certificate))) as rec:
        _log_static(rec, a, report_md)
        for name in certificate:
            _place_in_km(rec, f"/analysis/certificate/{name}", a.spec)
        for k, own in enumerate(theta):
            _log_slice(rec, a, k, float(own), share, (origins, length, half))
            for name, status in certificate.items():
                image = _verdict_image(status[:, :, k].numpy())
                rec.log(f"/analysis/certificate/{name}/image", rr.Image(image))
