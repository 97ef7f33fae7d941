"""Recorded evaluation episodes as one rerun (0.41) recording, ``eval.rrd``.

Open it with ``rerun eval.rrd``; the file carries a default blueprint (a top-down map, the
time series, the event log and the run properties).

Entity layout (one recording per run; ``<controller>`` is escaped as an entity-path part, so
``random+safeguards`` is stored as ``random\\+safeguards``)::

    /properties/<name>                          TextDocument, static: run properties
                                                (config YAML, seed, ...); the same values are
                                                also sent as rerun recording properties
    /runs/<scenario>/<controller>/ep<k>/
        map/swarm          LineStrips2D, static: path of the swarm centre (world frame, m)
        map/set_point      LineStrips2D, static: path of the formation set point
        map/drone          LineStrips2D, static: path of the drone
        map/heading        Arrows2D, static: drone heading every 10 steps, 500 m long
        map/zigzags        Points2D, static: where the heading relative to the swarm flips
                           sign (hysteresis ``zigzag_threshold_deg``, as in the metrics)
        series/distance         Scalars: distance drone to set point (m); each series
                                carries a static SeriesLines (controller colour, name)
        series/speed            Scalars: drone airspeed (m/s)
        series/rel_heading_deg  Scalars: drone heading minus swarm heading (deg)
        events/safeguards  TextLog: a row each time a safeguard flag turns on
        events/violation   TextLog: a row at each step the direction constraint is broken

Time series and events live on two timelines: ``step`` (sequence, 0 = reset) and
``sim_time`` (duration, ``step * dt`` seconds). Only the ``length + 1`` valid rows of each
episode are written (the padding after an episode ends is dropped). World ``y`` points
north: rerun's 2D view draws ``y`` downward (rerun issue #1387), so ``/runs`` carries a
static mirror ``Transform3D(scale=[1, -1, 1])`` that puts north at the top of the map.
"""

from __future__ import annotations

import math
import uuid
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from rlctl.io import atomic_path

if TYPE_CHECKING:
    from rlctl.evaluate.runner import EpisodeBatch

APP_ID = "rlctl"
HEADING_EVERY = 10
"""Steps between two heading arrows on the map."""
HEADING_LENGTH = 500.0
"""Length of a heading arrow (m)."""

SAFEGUARD_EVENTS = {
    "safeguard_direction": "direction safeguard on",
    "safeguard_speed": "speed safeguard on",
    "safeguard_convergence": "convergence safeguard on",
}
SWARM_COLOR = (150, 150, 150)
SET_POINT_COLOR = (90, 200, 120)
ZIGZAG_COLOR = (255, 160, 0)
CONTROLLER_COLORS = [
    (66, 135, 245),
    (235, 80, 80),
    (170, 100, 230),
    (40, 190, 200),
    (230, 200, 50),
    (240, 120, 200),
]
LINE_RADIUS = rr.components.Radius.ui_points(1.5)
NAMESPACE = uuid.UUID("6f1d3c5e-2a47-4b8e-9d0c-1f2e3a4b5c6d")


def recording_id(run_id: str) -> uuid.UUID:
    """The recording id of a run: the same ``run_id`` always gives the same recording."""
    return uuid.uuid5(NAMESPACE, run_id)


def episode_path(scenario: str, controller: str, episode: int) -> str:
    """``/runs/<scenario>/<controller>/ep<episode>``, each part escaped (``+`` -> ``\\+``)."""
    return rr.new_entity_path(["runs", scenario, controller, f"ep{episode}"])


def zigzag_steps(rel_heading: np.ndarray, threshold_deg: float) -> np.ndarray:
    """Steps where the side of the relative heading flips (``EpisodeTracker`` rule).

    The side becomes +1 beyond +threshold and -1 beyond -threshold and is kept in between;
    a zigzag is a change of side once a side has been taken. Row 0 is the reset state.
    """
    threshold = math.radians(threshold_deg)
    raw = np.where(rel_heading > threshold, 1, np.where(rel_heading < -threshold, -1, 0))
    last = np.maximum.accumulate(np.where(raw != 0, np.arange(len(raw)), 0))
    side = raw[last]
    flips = (side[1:] != side[:-1]) & (side[:-1] != 0)
    return np.flatnonzero(flips) + 1


def rising_edges(flag: np.ndarray) -> np.ndarray:
    """Rows where a boolean flag is on and was off before (or is on at row 0)."""
    flag = flag.astype(bool)
    previous = np.concatenate(([False], flag[:-1]))
    return np.flatnonzero(flag & ~previous)


SERIES_VIEWS = {
    "distance": "distance to set point (m)",
    "speed": "speed (m/s)",
    "rel_heading_deg": "heading relative to swarm (deg)",
}


def blueprint(episodes: list[str]) -> rrb.Blueprint:
    """Map on the left; one plot per series, the event log and run properties on the right.

    ``episodes`` are the escaped entity paths ``/runs/<scenario>/<controller>/ep<k>``: view
    contents only accept ``/**`` as a suffix, so each view lists its entities of every episode.
    """

    def contents(name: str) -> list[str]:
        return [f"+ {episode}/{name}" for episode in episodes]

    link = rrb.TimeAxis(link=rrb.components.LinkAxis.LinkToGlobal)
    plots = [
        rrb.TimeSeriesView(name=title, contents=contents(f"series/{name}"), axis_x=link)
        for name, title in SERIES_VIEWS.items()
    ]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial2DView(name="map (north up)", contents=contents("map/**")),
            rrb.Vertical(
                *plots,
                rrb.Tabs(
                    rrb.TextLogView(name="events", contents=contents("events/**")),
                    rrb.TextDocumentView(name="properties", origin="/properties"),
                ),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=False,
    )


def _numpy(traces: dict, key: str, rows: int, episode: int) -> np.ndarray:
    """``traces[key][:rows, episode]`` as numpy, a trailing singleton dimension dropped."""
    value = traces[key][:rows, episode].detach().cpu().numpy()
    if value.ndim == 2 and value.shape[1] == 1:
        value = value[:, 0]
    return value


def log_episode(
    rec: rr.RecordingStream,
    base: str,
    traces: dict,
    episode: int,
    length: int,
    *,
    dt: float,
    zigzag_threshold_deg: float,
    color: tuple[int, int, int],
    label: str,
    zone_names: list[str] | None = None,
) -> None:
    rows = length + 1

    def get(key):
        return _numpy(traces, key, rows, episode)

    drone = get("drone_pos").astype(np.float32)
    heading = get("drone_heading")
    rel_heading = get("rel_heading")

    rec.log(
        f"{base}/map/swarm",
        rr.LineStrips2D([get("swarm_pos")], colors=SWARM_COLOR, radii=LINE_RADIUS),
        static=True,
    )
    rec.log(
        f"{base}/map/set_point",
        rr.LineStrips2D([get("set_pos")], colors=SET_POINT_COLOR, radii=LINE_RADIUS),
        static=True,
    )
    rec.log(
        f"{base}/map/drone",
        rr.LineStrips2D([drone], colors=color, radii=LINE_RADIUS),
        static=True,
    )
    every = np.arange(0, rows, HEADING_EVERY)
    vectors = HEADING_LENGTH * np.stack((np.cos(heading[every]), np.sin(heading[every])), -1)
    rec.log(
        f"{base}/map/heading",
        rr.Arrows2D(origins=drone[every], vectors=vectors, colors=color, radii=LINE_RADIUS),
        static=True,
    )
    zigzags = zigzag_steps(rel_heading, zigzag_threshold_deg)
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

    steps = np.arange(rows)
    series = {
        "distance": get("distance"),
        "speed": get("speed"),
        "rel_heading_deg": np.degrees(rel_heading),
    }
    for name, values in series.items():
        style = rr.SeriesLines(colors=color, names=label, widths=1.0)
        rec.log(f"{base}/series/{name}", style, static=True)
        rec.send_columns(
            f"{base}/series/{name}",
            indexes=_time_columns(steps, dt),
            columns=rr.Scalars.columns(scalars=values.astype(np.float64)),
        )

    # Safeguard flags come from the policy acting at step t: rows 0 .. length - 1 are the
    # actions of the episode (row ``length`` acts on the final state and is not applied).
    event_steps, event_text = [], []
    for key, text in SAFEGUARD_EVENTS.items():
        if key in traces and length > 0:
            on = rising_edges(_numpy(traces, key, length, episode))
            event_steps.append(on)
            event_text.extend([text] * len(on))
    if event_text:
        at = np.concatenate(event_steps)
        order = np.argsort(at, kind="stable")
        rec.send_columns(
            f"{base}/events/safeguards",
            indexes=_time_columns(at[order], dt),
            columns=rr.TextLog.columns(
                text=[event_text[i] for i in order], level=["WARN"] * len(order)
            ),
        )

    if "zone" in traces and length > 0:  # the supervisor's allocation, logged as it switches
        zone = _numpy(traces, "zone", length, episode).astype(np.int64)
        switches = np.concatenate(([0], np.flatnonzero(np.diff(zone)) + 1))
        names = zone_names or []
        text = [f"zone {names[z] if 0 <= z < len(names) else z}" for z in zone[switches].tolist()]
        rec.send_columns(
            f"{base}/events/zone",
            indexes=_time_columns(switches, dt),
            columns=rr.TextLog.columns(text=text, level=["INFO"] * len(text)),
        )

    broken = np.flatnonzero(get("violation").astype(bool))
    if len(broken):
        text = [
            f"direction constraint broken (relative heading {np.degrees(rel_heading[s]):+.1f} deg)"
            for s in broken
        ]
        rec.send_columns(
            f"{base}/events/violation",
            indexes=_time_columns(broken, dt),
            columns=rr.TextLog.columns(text=text, level=["ERROR"] * len(broken)),
        )


ZONE_COLORS = {"rl": (40, 120, 230), "proportional": (90, 200, 120), "pursuit": (230, 150, 40)}


def log_allocation_map(rec: rr.RecordingStream, supervisor) -> None:
    """``/supervisor/map/<zone>``: each zone's outline (m, relative frame), by controller."""
    from rlctl.controllers.supervisor import drawing_radius, zone_polygon

    r_max = drawing_radius(supervisor)
    rec.log("/supervisor", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
    for zone in supervisor.zones:
        rec.log(
            f"/supervisor/map/{zone.name}",
            rr.LineStrips2D(
                [zone_polygon(zone, r_max)],
                colors=ZONE_COLORS.get(zone.controller, (120, 120, 120)),
                labels=[f"{zone.name}: {zone.controller}"],
                radii=rr.components.Radius.ui_points(2.0),
            ),
            static=True,
        )
    rec.log(
        "/supervisor/map/set_position",
        rr.Points2D([[0.0, 0.0]], labels=["set position"]),
        static=True,
    )


def _time_columns(steps: np.ndarray, dt: float) -> list[rr.TimeColumn]:
    return [
        rr.TimeColumn("step", sequence=steps.astype(np.int64)),
        rr.TimeColumn("sim_time", duration=steps.astype(np.float64) * dt),
    ]


def write_eval_recording(
    path: Path,
    recorded: dict[tuple[str, str], EpisodeBatch],
    *,
    run_id: str,
    properties: dict[str, str],
    dt: float,
    zigzag_threshold_deg: float,
    supervisor=None,
) -> None:
    """Write the recorded episodes of an evaluation to ``path`` (an ``.rrd``), atomically.

    The recording id is a UUID5 of ``run_id``: the same run always gets the same id. The
    file is written next to ``path`` and renamed onto it once closed (footer included).
    """
    path = Path(path)
    controllers = list(dict.fromkeys(controller for _, controller in recorded))
    default_blueprint = blueprint(
        [
            episode_path(scenario, controller, k)
            for (scenario, controller), batch in recorded.items()
            for k in range(len(batch.lengths))
        ]
    )
    with atomic_path(path) as tmp:
        rec = rr.RecordingStream(APP_ID, recording_id=recording_id(run_id))
        rec.save(tmp, default_blueprint=default_blueprint)
        try:
            rec.send_recording_name(run_id)
            if properties:
                rec.send_property("run", rr.AnyValues(**properties))
            for name, value in properties.items():
                doc = rr.TextDocument(value, media_type="text/plain")
                rec.log(["properties", name], doc, static=True)
            rec.log("/runs", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
            colors = {
                c: CONTROLLER_COLORS[i % len(CONTROLLER_COLORS)] for i, c in enumerate(controllers)
            }
            zone_names = None
            if supervisor is not None:
                zone_names = [f"{z.name} ({z.controller})" for z in supervisor.zones]
                log_allocation_map(rec, supervisor)
            for (scenario, controller), batch in recorded.items():
                for k, length in enumerate(batch.lengths.tolist()):
                    log_episode(
                        rec,
                        episode_path(scenario, controller, k),
                        batch.traces,
                        k,
                        int(length),
                        dt=dt,
                        zigzag_threshold_deg=zigzag_threshold_deg,
                        color=colors[controller],
                        label=f"{scenario}/{controller}/ep{k}",
                        zone_names=zone_names,
                    )
            rec.flush()
        finally:
            rec.disconnect()  # closes the file sink: footer written before the rename
