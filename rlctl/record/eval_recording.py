"""``eval.rrd``: the recorded episodes of an evaluation, with a default blueprint.

Open it with ``rlctl view RUN_DIR`` (or ``rerun eval.rrd``). Entity layout (``<controller>``
is escaped as an entity-path part, so ``random+safeguards`` is stored as
``random\\+safeguards``)::

    /properties/<name>                      TextDocument, static: run properties (config
                                            YAML, seed); also sent as recording properties
    /runs/<scenario>/<controller>/ep<k>/    one episode: map/, series/, events/
                                            (``rlctl.record.episode``)
    /supervisor/map/<zone>                  the allocation map, when ``supervised`` ran

World ``y`` points north: ``/runs`` and ``/supervisor`` carry a static mirror that puts
north at the top of the 2D view.
"""

from __future__ import annotations

from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb

from rlctl.output.recording import NORTH_UP, open_recording
from rlctl.record.episode import (
    OTHER_ZONE_COLOR,
    SERIES_VIEWS,
    ZONE_COLORS,
    Episode,
    log_episode,
)

CONTROLLER_COLORS = [
    (66, 135, 245),
    (235, 80, 80),
    (170, 100, 230),
    (40, 190, 200),
    (230, 200, 50),
    (240, 120, 200),
]


def episode_path(scenario: str, controller: str, episode: int) -> str:
    """``/runs/<scenario>/<controller>/ep<episode>``, each part escaped (``+`` -> ``\\+``)."""
    return rr.new_entity_path(["runs", scenario, controller, f"ep{episode}"])


def legend_of(series: str) -> rrb.PlotLegend:
    """One legend, on the distance plot, in its top-right corner, which a falling distance
    leaves empty; the other plots share its colours (one per episode series, up to
    scenarios x controllers x episodes of them) and show none, so none is covered."""
    if series == "distance":
        return rrb.PlotLegend(corner=rrb.components.Corner2D.RightTop)
    return rrb.PlotLegend(visible=False)


def blueprint(episodes: list[str]) -> rrb.Blueprint:
    """Map on the left; one plot per series, the event log and run properties on the right.

    ``episodes`` are the escaped entity paths ``/runs/<scenario>/<controller>/ep<k>``: view
    contents only accept ``/**`` as a suffix, so each view lists its entities of every episode.
    """

    def contents(name: str) -> list[str]:
        return [f"+ {episode}/{name}" for episode in episodes]

    link = rrb.TimeAxis(link=rrb.components.LinkAxis.LinkToGlobal)
    plots = [
        rrb.TimeSeriesView(
            name=title,
            contents=contents(f"series/{name}"),
            axis_x=link,
            plot_legend=legend_of(name),
        )
        for name, title in SERIES_VIEWS.items()
    ]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial2DView(name="map (north up)", contents=contents("map/**")),
                rrb.Spatial2DView(
                    name="swarm frame: drone - set point (m, swarm flies to +x)",
                    contents=contents("frame/**"),
                ),
            ),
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


def log_allocation_map(rec: rr.RecordingStream, zones: list[tuple[str, str, list]]) -> None:
    """``/supervisor/map/<zone>``: each zone's outline (m, relative frame), by controller."""
    rec.log("/supervisor", NORTH_UP, static=True)
    for name, controller, outline in zones:
        rec.log(
            f"/supervisor/map/{name}",
            rr.LineStrips2D(
                [outline],
                colors=ZONE_COLORS.get(controller, OTHER_ZONE_COLOR),
                labels=[f"{name}: {controller}"],
                radii=rr.components.Radius.ui_points(2.0),
            ),
            static=True,
        )
    rec.log(
        "/supervisor/map/set_position",
        rr.Points2D([[0.0, 0.0]], labels=["set position"]),
        static=True,
    )


def write_eval_recording(
    path: Path,
    recorded: dict,
    *,
    run_id: str,
    properties: dict[str, str],
    dt: float,
    zones: list[tuple[str, str, list]] | None = None,
) -> None:
    """Write the recorded episodes ``{(scenario, controller): EpisodeBatch}`` to ``path``.

    The recording id is a UUID5 of ``run_id``: the same run always gets the same id.
    """
    controllers = list(dict.fromkeys(controller for _, controller in recorded))
    colors = {c: CONTROLLER_COLORS[i % len(CONTROLLER_COLORS)] for i, c in enumerate(controllers)}
    paths = [
        episode_path(scenario, controller, episode)
        for (scenario, controller), batch in recorded.items()
        for episode in batch.traced_episodes()
    ]
    with open_recording(path, run_id, blueprint(paths)) as rec:
        if properties:
            rec.send_property("run", rr.AnyValues(**properties))
        for name, value in properties.items():
            rec.log(
                ["properties", name], rr.TextDocument(value, media_type="text/plain"), static=True
            )
        rec.log("/runs", NORTH_UP, static=True)
        zone_names = None
        if zones is not None:
            zone_names = [f"{name} ({controller})" for name, controller, _ in zones]
            log_allocation_map(rec, zones)
        for (scenario, controller), batch in recorded.items():
            traced = zip(batch.traced_episodes(), batch.lengths.tolist(), strict=True)
            for k, (episode, length) in enumerate(traced):
                # the reference's episode k (trace column k) was flown by one member
                member = batch.flown_by[k] if batch.flown_by else controller
                by = "" if member == controller else f" (flown by {member})"
                log_episode(
                    rec,
                    episode_path(scenario, controller, episode),
                    Episode(batch.traces, k, int(length), dt),
                    color=colors[controller],
                    label=f"{scenario}/{controller}/ep{episode}{by}",
                    zone_names=zone_names,
                )
