"""``record.video=true``: each recorded episode as an animated GIF, in the swarm's frame.

The frames are the Gymnasium env's ``rgb_array`` frames (``rlctl.envs.render``): the set
point (green) at the centre, the drone (blue) with its heading and trail, the compliant
half-plane's edge (red). A GIF needs no video codec on the user's machine (imageio writes
it through Pillow) and plays in a browser or a markdown preview.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import imageio.v3 as iio
import numpy as np

from rlctl.envs.render import draw_frame, fit_scale
from rlctl.output.atomic import atomic_path
from rlctl.record.episode import Episode, swarm_frame_path

MAX_FRAMES = 150
"""Frames per video at most: a long episode is drawn at evenly spaced steps."""
FRAME_MS = 70
"""Display time of one frame (ms; GIF stores hundredths): 150 frames play in 10.5 s.
Pillow merges identical consecutive frames (their times add up), so a GIF can hold fewer."""


def episode_frames(ep: Episode) -> np.ndarray:
    """[F, 256, 256, 3] uint8: the episode at up to ``MAX_FRAMES`` evenly spaced steps, the
    first and the last included, at one scale; each frame's trail is the steps up to it
    (the latest ``rlctl.envs.render.TRAIL`` of them)."""
    path = swarm_frame_path(ep)
    rel_heading = ep.get("rel_heading")
    rows = np.unique(np.linspace(0, ep.length, min(ep.length + 1, MAX_FRAMES)).round())
    scale = fit_scale(path)  # one scale for the whole episode: the view does not zoom
    frames = [draw_frame(path[: r + 1], float(rel_heading[r]), scale) for r in rows.astype(int)]
    return np.stack(frames)


def write_episode_videos(directory: Path, recorded: dict, dt: float) -> list[Path]:
    """``directory/<scenario>/<controller>/ep<k>.gif`` for each recorded episode of
    ``{(scenario, controller): EpisodeBatch}``, each written atomically; the paths. An
    earlier run's videos in ``directory`` are removed first: they would mix with these."""
    shutil.rmtree(directory, ignore_errors=True)
    written = []
    for (scenario, controller), batch in recorded.items():
        traced = zip(batch.traced_episodes(), batch.lengths.tolist(), strict=True)
        for k, (episode, length) in enumerate(traced):
            frames = episode_frames(Episode(batch.traces, k, int(length), dt))
            path = directory / scenario / controller / f"ep{episode}.gif"
            with atomic_path(path) as tmp:
                iio.imwrite(tmp, frames, extension=".gif", duration=FRAME_MS, loop=0)
            written.append(path)
    return written
