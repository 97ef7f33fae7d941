"""A top-down frame of one drone in its swarm's frame, as an RGB array (Gymnasium's
``render_mode="rgb_array"``, so ``RecordVideo`` and SB3 work unchanged).

The view is centred on the set position, along-track to the right: the set point (green),
the drone (blue) with its heading, its trail (grey) and the compliant half-plane's edge
(the lateral axis through the drone, red: the drone's velocity must not point left of it).
The scale fits the trail; the frame is drawn with numpy alone, no display needed.
"""

from __future__ import annotations

import math

import numpy as np

SIZE = 256
"""Frame width and height (pixels)."""
TRAIL = 400
"""Steps of the trail drawn (the latest): a frame costs the same late in a long episode."""


def _pixels(points: np.ndarray, half_width: float) -> np.ndarray:
    """[K, 2] metres (along, lateral) -> [K, 2] (row, column) pixels."""
    scaled = (points / half_width + 1.0) / 2.0 * (SIZE - 1)
    return np.stack((SIZE - 1 - scaled[:, 1], scaled[:, 0]), axis=1)


def _disc(frame: np.ndarray, centre: np.ndarray, radius: float, colour) -> None:
    rows, cols = np.ogrid[:SIZE, :SIZE]
    frame[(rows - centre[0]) ** 2 + (cols - centre[1]) ** 2 <= radius**2] = colour


def _polyline(frame: np.ndarray, path: np.ndarray, colour) -> None:
    """Segments ``path[i] -> path[i + 1]`` ([K, 2] pixels), each sampled at
    max(|delta|) + 2 evenly spaced points, all segments in one numpy pass."""
    a, b = path[:-1], path[1:]
    if len(a) == 0:
        return
    n = np.abs(b - a).max(axis=1).astype(int) + 2
    segment = np.repeat(np.arange(len(a)), n)
    index = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)  # 0 .. n_i - 1 per segment
    t = index / np.repeat(n - 1, n)
    points = np.round(a[segment] + (b - a)[segment] * t[:, None]).astype(int)
    inside = ((points >= 0) & (points < SIZE)).all(axis=1)
    frame[points[inside, 0], points[inside, 1]] = colour


def _line(frame: np.ndarray, a: np.ndarray, b: np.ndarray, colour) -> None:
    _polyline(frame, np.stack((a, b)), colour)


def fit_scale(trail: np.ndarray) -> float:
    """Half the frame's width (m) that shows every finite point of ``trail`` [K, 2]."""
    finite = trail[np.isfinite(trail).all(axis=1)]
    return max(500.0, 1.15 * float(np.abs(finite).max(initial=0.0)))


def draw_frame(
    trail: np.ndarray, rel_heading: float, half_width: float | None = None
) -> np.ndarray:
    """``trail`` [K, 2]: the drone minus its set position in the swarm frame (m), oldest
    first; ``rel_heading`` (rad) the drone's heading relative to the swarm's. ``half_width``
    (m) fixes the scale (a video keeps one); None fits it to the latest trail."""
    frame = np.full((SIZE, SIZE, 3), 255, dtype=np.uint8)
    trail = trail[np.isfinite(trail).all(axis=1)][-TRAIL:]
    if len(trail) == 0 or not math.isfinite(rel_heading):
        return frame  # nothing finite to draw
    half_width = fit_scale(trail) if half_width is None else half_width
    centre = _pixels(np.zeros((1, 2)), half_width)[0]
    _line(frame, np.array([0, centre[1]]), np.array([SIZE - 1, centre[1]]), (225, 225, 225))
    _line(frame, np.array([centre[0], 0]), np.array([centre[0], SIZE - 1]), (225, 225, 225))
    path = _pixels(trail, half_width)
    _polyline(frame, path, (150, 150, 150))
    drone = path[-1]
    _line(frame, drone + np.array([-SIZE, 0]), drone + np.array([SIZE, 0]), (230, 120, 120))
    nose = drone + 14 * np.array([-math.sin(rel_heading), math.cos(rel_heading)])
    _line(frame, drone, nose, (20, 60, 200))
    _disc(frame, centre, 4, (30, 160, 60))
    _disc(frame, drone, 4, (20, 60, 200))
    return frame
