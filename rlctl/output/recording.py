"""Opening a rerun recording: one file, one deterministic id, one default blueprint.

``open_recording`` streams into a temporary file next to the target, and renames it onto
the target only after the stream is closed (the footer written), so a reader never opens a
truncated ``.rrd``.
"""

from __future__ import annotations

import contextlib
import uuid
from pathlib import Path

import rerun as rr

from rlctl.output.atomic import atomic_path

APP_ID = "rlctl"
NAMESPACE = uuid.UUID("6f1d3c5e-2a47-4b8e-9d0c-1f2e3a4b5c6d")
NORTH_UP = rr.Transform3D(scale=[1.0, -1.0, 1.0])
"""rerun's 2D view draws y downward (rerun issue #1387); this mirror puts north at the top."""


def recording_id(run_id: str) -> uuid.UUID:
    """The recording id of a run: the same ``run_id`` always gives the same recording."""
    return uuid.uuid5(NAMESPACE, run_id)


@contextlib.contextmanager
def open_recording(path: Path, run_id: str, blueprint):
    """Yield a ``RecordingStream`` saving to ``path`` with ``blueprint`` as its default."""
    with atomic_path(Path(path)) as tmp:
        rec = rr.RecordingStream(APP_ID, recording_id=recording_id(run_id))
        rec.save(tmp, default_blueprint=blueprint)
        try:
            rec.send_recording_name(run_id)
            yield rec
            rec.flush()
        finally:
            rec.disconnect()  # closes the file sink: footer written before the rename
