"""One recorded episode in a rerun stream: its map, its time series and its events.

Entity layout under the episode's ``base`` path::

    map/swarm          LineStrips2D, static: path of the swarm centre (world frame, m)
    map/set_point      LineStrips2D, static: path of the formation set point
    map/drone          LineStrips2D, static: path of the drone
    map/heading        Arrows2D, static: drone heading every 10 steps, 500 m long
    map/zigzags        Points2D, static: where a zigzag ends (the metrics' own rule)
    map/now/{drone,set_point,swarm}  Points2D per step: where each is at the step
                       scrubbed to (the paths above stay as the trail)
    frame/path         LineStrips2D, static: the drone relative to its set point in the
                       swarm frame (m; +x along the swarm's velocity): where weaving shows
    frame/set_point    Points2D, static: the origin of that frame
    frame/drone        Points2D per step; frame/heading Arrows2D per step: the drone's
                       heading relative to the swarm; frame/cone Arrows2D per step: the
                       constraint's edges (+-90 deg) from the drone, a heading between them
                       is compliant
    series/distance         Scalars: distance drone to set point (m); each series
                            carries a static SeriesLines (controller colour, name)
    series/speed            Scalars: drone airspeed (m/s)
    series/rel_heading_deg  Scalars: drone heading minus swarm heading (deg)
    series/who_flew         Scalars, with safeguards only: whose heading was flown at each
                            step (0 = the controller's own, 1 = PROPORTIONAL through the
                            direction rule, 2 = through the convergence rule)
    events/safeguards  TextLog: a row each time a safeguard flag turns on, and off
    events/zone        TextLog: the supervisor's zone, each time it switches
    events/violation   TextLog: a row at each step the direction constraint is broken

Time series and events live on two timelines: ``step`` (sequence, 0 = reset) and
``sim_time`` (duration, ``step * dt`` seconds). Only the ``length + 1`` valid rows of an
episode are written (the padding after it ends is dropped).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import rerun as rr
import torch

from rlctl.sim.physics import rotate

HEADING_EVERY = 10
"""Steps between two heading arrows on the map."""
HEADING_LENGTH = 500.0
"""Length of a heading arrow (m)."""
FRAME_ARROW = 1000.0
"""Length of the swarm-frame view's heading and constraint-edge arrows (m)."""
SAFEGUARD_EVENTS = {
    "safeguard_direction": "direction safeguard on",
    "safeguard_speed": "speed safeguard on",
    "safeguard_convergence": "convergence safeguard on",
}
SWARM_COLOR = (150, 150, 150)
SET_POINT_COLOR = (90, 200, 120)
ZIGZAG_COLOR = (255, 160, 0)
ZONE_COLORS = {"rl": (40, 120, 230), "proportional": (90, 200, 120), "pursuit": (230, 150, 40)}
"""Supervisor zones by controller, in the recordings and the PNG allocation map alike."""
OTHER_ZONE_COLOR = (120, 120, 120)
LINE_RADIUS = rr.components.Radius.ui_points(1.5)
SERIES_VIEWS = {
    "distance": "distance to set point (m)",
    "speed": "speed (m/s)",
    "rel_heading_deg": "heading relative to swarm (deg)",
    "who_flew": "who flew: 0 own, 1 direction, 2 convergence rule",
}


@dataclass
class Episode:
    """Rows ``0 .. length`` of one recorded episode, as numpy arrays by trace key."""

    traces: dict
    index: int
    length: int
    dt: float

    def get(self, key: str, rows: int | None = None) -> np.ndarray:
        """``traces[key][:rows, index]``, a trailing singleton dimension dropped."""
        rows = self.length + 1 if rows is None else rows
        value = self.traces[key][:rows, self.index].detach().cpu().numpy()
        if value.ndim == 2 and value.shape[1] == 1:
            value = value[:, 0]
        return value

    def time_columns(self, steps: np.ndarray) -> list[rr.TimeColumn]:
        """The ``step`` and ``sim_time`` (s) timelines of rows sent at ``steps``."""
        return [
            rr.TimeColumn("step", sequence=steps.astype(np.int64)),
            rr.TimeColumn("sim_time", duration=steps.astype(np.float64) * self.dt),
        ]


def rising_edges(flag: np.ndarray) -> np.ndarray:
    """Rows where a boolean flag is on and was off before (or is on at row 0)."""
    flag = flag.astype(bool)
    previous = np.concatenate(([False], flag[:-1]))
    return np.flatnonzero(flag & ~previous)


def falling_edges(flag: np.ndarray) -> np.ndarray:
    """Rows where a boolean flag is off and was on before: a span's end."""
    flag = flag.astype(bool)
    previous = np.concatenate(([False], flag[:-1]))
    return np.flatnonzero(~flag & previous)


def _per_step(rec, path: str, ep: Episode, style, columns, per_step: int = 1) -> None:
    """``per_step`` instances per step on the step/sim_time timelines (scrubbing moves
    them), drawn in the static ``style``."""
    steps = np.arange(ep.length + 1)
    rec.log(path, style, static=True)
    lengths = np.full(len(steps), per_step, dtype=np.int32)
    rec.send_columns(path, indexes=ep.time_columns(steps), columns=columns.partition(lengths))


def swarm_frame_path(ep: Episode) -> np.ndarray:
    """[length + 1, 2] float32: the drone minus its set point in the swarm's frame (m; x
    along the swarm's velocity, y to its left), row by row."""
    swarm_heading = torch.from_numpy(ep.get("drone_heading") - ep.get("rel_heading"))
    gap = torch.from_numpy(ep.get("drone_pos") - ep.get("set_pos"))
    return rotate(gap, -swarm_heading).numpy().astype(np.float32)


def log_motion(rec: rr.RecordingStream, base: str, ep: Episode, color) -> None:
    """Moving drone, set point and swarm on the map; the swarm-frame view of the drone."""
    now = rr.components.Radius.ui_points(5.0)
    for name, key, colour in (
        ("drone", "drone_pos", color),
        ("set_point", "set_pos", SET_POINT_COLOR),
        ("swarm", "swarm_pos", SWARM_COLOR),
    ):
        positions = rr.Points2D.columns(positions=ep.get(key).astype(np.float32))
        style = rr.Points2D.from_fields(colors=colour, radii=now)
        _per_step(rec, f"{base}/map/now/{name}", ep, style, positions)
    rel_heading = ep.get("rel_heading")
    rel = swarm_frame_path(ep)
    strip = rr.LineStrips2D([rel], colors=color, radii=LINE_RADIUS)
    rec.log(f"{base}/frame/path", strip, static=True)
    origin = rr.Points2D([[0.0, 0.0]], colors=SET_POINT_COLOR, radii=now, labels=["set point"])
    rec.log(f"{base}/frame/set_point", origin, static=True)
    style = rr.Points2D.from_fields(colors=color, radii=now)
    _per_step(rec, f"{base}/frame/drone", ep, style, rr.Points2D.columns(positions=rel))
    heading = FRAME_ARROW * np.stack((np.cos(rel_heading), np.sin(rel_heading)), -1)
    arrows = rr.Arrows2D.columns(origins=rel, vectors=heading.astype(np.float32))
    _per_step(rec, f"{base}/frame/heading", ep, rr.Arrows2D.from_fields(colors=color), arrows)
    # the two edges of the compliant half-plane, +-90 deg from the swarm's velocity
    edges = np.tile([[0.0, FRAME_ARROW], [0.0, -FRAME_ARROW]], (len(rel), 1)).astype(np.float32)
    cone = rr.Arrows2D.columns(origins=np.repeat(rel, 2, axis=0), vectors=edges)
    style = rr.Arrows2D.from_fields(colors=SWARM_COLOR)
    _per_step(rec, f"{base}/frame/cone", ep, style, cone, per_step=2)


def log_map(rec: rr.RecordingStream, base: str, ep: Episode, color) -> None:
    """Paths of swarm, set point and drone, heading arrows and zigzag points (static)."""
    drone = ep.get("drone_pos").astype(np.float32)
    heading = ep.get("drone_heading")
    for name, key, colour in (
        ("swarm", "swarm_pos", SWARM_COLOR),
        ("set_point", "set_pos", SET_POINT_COLOR),
    ):
        strip = rr.LineStrips2D([ep.get(key)], colors=colour, radii=LINE_RADIUS)
        rec.log(f"{base}/map/{name}", strip, static=True)
    rec.log(
        f"{base}/map/drone", rr.LineStrips2D([drone], colors=color, radii=LINE_RADIUS), static=True
    )
    every = np.arange(0, ep.length + 1, HEADING_EVERY)
    vectors = HEADING_LENGTH * np.stack((np.cos(heading[every]), np.sin(heading[every])), -1)
    rec.log(
        f"{base}/map/heading",
        rr.Arrows2D(origins=drone[every], vectors=vectors, colors=color, radii=LINE_RADIUS),
        static=True,
    )
    zigzags = np.flatnonzero(ep.get("zigzag").astype(bool))
    rec.log(
        f"{base}/map/zigzags",
        rr.Points2D(
            drone[zigzags],
            colors=ZIGZAG_COLOR,
            radii=rr.components.Radius.ui_points(3.0),
            labels=[f"step {s}" for s in zigzags],
            show_labels=False,
        ),
        static=True,
    )


def log_series(rec: rr.RecordingStream, base: str, ep: Episode, color, label: str) -> None:
    """Distance, speed and relative heading on the step / sim_time timelines."""
    series = {
        "distance": ep.get("distance"),
        "speed": ep.get("speed"),
        "rel_heading_deg": np.degrees(ep.get("rel_heading")),
    }
    if "safeguard_direction" in ep.traces:  # the attribution of metrics.csv, step by step
        direction = ep.get("safeguard_direction").astype(bool)
        convergence = ep.get("safeguard_convergence").astype(bool)
        series["who_flew"] = np.where(direction, 1.0, np.where(convergence, 2.0, 0.0))
    steps = np.arange(ep.length + 1)
    for name, values in series.items():
        rec.log(
            f"{base}/series/{name}",
            rr.SeriesLines(colors=color, names=label, widths=1.0),
            static=True,
        )
        rec.send_columns(
            f"{base}/series/{name}",
            indexes=ep.time_columns(steps),
            columns=rr.Scalars.columns(scalars=values.astype(np.float64)),
        )


def _send_log(rec, path: str, ep: Episode, steps, text: list[str], level: str) -> None:
    rec.send_columns(
        path,
        indexes=ep.time_columns(np.asarray(steps)),
        columns=rr.TextLog.columns(text=text, level=[level] * len(text)),
    )


def log_events(
    rec: rr.RecordingStream, base: str, ep: Episode, zone_names: list[str] | None = None
) -> None:
    """Safeguard switch-ons, supervisor zone switches and direction-constraint breaches.

    Flags and zones come from the policy acting at step t: rows 0 .. length - 1 are the
    actions of the episode (row ``length`` acts on the final state and is not applied).
    """
    steps, text = [], []
    for key, what in SAFEGUARD_EVENTS.items():
        if key in ep.traces and ep.length > 0:
            flag = ep.get(key, ep.length)
            on, off = rising_edges(flag), falling_edges(flag)
            steps += [on, off]
            text += [what] * len(on) + [what.replace(" on", " off")] * len(off)
    if text:
        at = np.concatenate(steps)
        order = np.argsort(at, kind="stable")
        _send_log(rec, f"{base}/events/safeguards", ep, at[order], [text[i] for i in order], "WARN")
    if "zone" in ep.traces and ep.length > 0:
        zone = ep.get("zone", ep.length).astype(np.int64)
        switches = np.concatenate(([0], np.flatnonzero(np.diff(zone)) + 1))
        names = zone_names or []
        labels = [f"zone {names[z] if 0 <= z < len(names) else z}" for z in zone[switches].tolist()]
        _send_log(rec, f"{base}/events/zone", ep, switches, labels, "INFO")
    rel_heading = ep.get("rel_heading")
    broken = np.flatnonzero(ep.get("violation").astype(bool))
    if len(broken):
        labels = [
            f"direction constraint broken (relative heading {np.degrees(rel_heading[s]):+.1f} deg)"
            for s in broken
        ]
        _send_log(rec, f"{base}/events/violation", ep, broken, labels, "ERROR")


def log_episode(
    rec: rr.RecordingStream,
    base: str,
    ep: Episode,
    *,
    color: tuple[int, int, int],
    label: str,
    zone_names: list[str] | None = None,
) -> None:
    """The three parts of one episode under ``base``."""
    log_map(rec, base, ep, color)
    log_motion(rec, base, ep, color)
    log_series(rec, base, ep, color, label)
    log_events(rec, base, ep, zone_names)
