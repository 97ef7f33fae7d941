"""``rlctl view RUN_DIR [--web]``: open a run's recordings in the rerun viewer.

Every ``.rrd`` under the run directory (eval.rrd, analysis.rrd, compare.rrd, ...) opens in
one viewer: native by default, or the offline web viewer bound to 127.0.0.1 with ``--web``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path


def recordings(run_dir: Path) -> list[Path]:
    """Every ``.rrd`` under ``run_dir``, sorted; exits with an error when there is none."""
    if not run_dir.is_dir():
        raise SystemExit(f"rlctl view: error: {run_dir}: no such directory")
    found = sorted(run_dir.rglob("*.rrd"))
    if not found:
        raise SystemExit(f"rlctl view: error: {run_dir}: no .rrd recordings in it")
    return found


def viewer_command(files: list[Path], web: bool, port: int | None = None) -> list[str]:
    """The ``python -m rerun`` command line opening ``files``; ``web`` binds to 127.0.0.1 only."""
    cmd = [sys.executable, "-m", "rerun"]
    if web:
        cmd += ["--web-viewer", "--bind", "127.0.0.1"]
        if port is not None:
            cmd += ["--web-viewer-port", str(port)]
    return cmd + [str(f) for f in files]


NO_DRIVER = (
    "rlctl view: error: the headless viewer could not start ({why}): it renders with "
    "Vulkan; install a driver (Debian/Ubuntu: apt-get install mesa-vulkan-drivers)"
)
LOAD_TIMEOUT = 120.0
"""Seconds a screenshot waits for the recordings to finish loading."""
SETTLE_PAUSE = 1.0
"""Seconds between two frames compared to see that the view stopped changing."""
SETTLE_TIMEOUT = 90.0
"""Seconds a screenshot waits at most for the view to stop changing."""


def screenshot(
    files: list[Path], out: Path, port: int = 9877, at: tuple[str, int] | None = None
) -> Path:
    """Open the recordings in a headless viewer, wait until it reports nothing loading (a
    screenshot taken before shows a download banner and empty plots), move the time cursor
    to ``at`` = (timeline, value) (default: the end of the current one, paused), paint
    until the view stops changing (``_settle``: chunks arrive on demand) and save it."""
    # rerun.experimental is the headless-viewer API: loaded only when a screenshot is asked
    from rerun.experimental import ViewerClient

    exe = Path(sys.executable).parent / "rerun"
    try:
        viewer = ViewerClient.spawn(
            headless=True,
            port=port,
            hide_welcome_screen=True,
            executable_path=str(exe) if exe.exists() else None,
        )
    except (ConnectionError, RuntimeError, OSError, TimeoutError) as err:
        raise SystemExit(NO_DRIVER.format(why=type(err).__name__)) from None
    try:
        viewer.open([str(f) for f in files])
        deadline = time.monotonic() + LOAD_TIMEOUT
        while viewer.get_state().loading:
            if time.monotonic() > deadline:
                raise SystemExit(f"rlctl view: error: still loading after {LOAD_TIMEOUT:.0f} s")
            time.sleep(0.25)
        at = at or _end_of_current_timeline(viewer)
        if at is not None:
            try:
                viewer.set_time(at[0], sequence=at[1], play_state="paused")
            except ConnectionError as err:  # the viewer's answer: no such timeline, ...
                why = str(err).splitlines()[0]
                raise SystemExit(f"rlctl view: error: --at {at[0]}={at[1]}: {why}") from None
        _settle(viewer)
        viewer.save_screenshot(str(out))
    finally:
        viewer.quit()
    return out


def _end_of_current_timeline(viewer) -> tuple[str, int] | None:
    """(timeline, its last time) of the active recording: without ``--at`` the screenshot
    shows the end, paused (the viewer would play from the start, and the plots follow a
    moving cursor)."""
    state = viewer.get_state()
    for recording in state.recordings:
        if recording.store_id == state.active_recording and recording.current_timeline:
            for timeline in recording.timelines:
                if timeline.name == recording.current_timeline and timeline.end is not None:
                    return timeline.name, timeline.end
    return None


def _settle(viewer) -> None:
    """Paint frames until two in a row, ``SETTLE_PAUSE`` apart, are the same. An ``.rrd``'s
    chunks are fetched on demand as the views ask for them, so the first frames after the
    load show a partial download (an empty learning curve in compare.rrd) and the
    viewer's start-up notice."""
    deadline = time.monotonic() + SETTLE_TIMEOUT
    previous = viewer.take_screenshot()
    while time.monotonic() < deadline:
        time.sleep(SETTLE_PAUSE)
        frame = viewer.take_screenshot()
        if frame == previous:
            return
        previous = frame
    print(
        f"rlctl view: warning: the view still changed after {SETTLE_TIMEOUT:.0f} s; "
        "the screenshot may show a partial download",
        file=sys.stderr,
    )


def _time_point(text: str) -> tuple[str, int]:
    """``TIMELINE=VALUE`` (``step=150``) for ``--at``."""
    timeline, sep, value = text.partition("=")
    if not sep or not value.lstrip("-").isdigit():
        raise argparse.ArgumentTypeError(f"--at {text!r}: allowed TIMELINE=INTEGER, e.g. step=150")
    return timeline, int(value)


def main(argv: list[str] | None = None) -> None:
    """``rlctl view`` on ``argv`` (the arguments after ``view``); exits with the viewer's status."""
    parser = argparse.ArgumentParser(prog="rlctl view", description=__doc__)
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--web", action="store_true", help="offline web viewer on 127.0.0.1")
    parser.add_argument("--port", type=int, help="web viewer port")
    parser.add_argument("--screenshot", type=Path, help="save a headless screenshot and exit")
    parser.add_argument(
        "--at", type=_time_point, help="with --screenshot: the time cursor, e.g. step=150"
    )
    args = parser.parse_args(argv)
    files = recordings(args.run_dir)
    if args.screenshot:
        print(screenshot(files, args.screenshot, at=args.at))
        return
    print("opening " + ", ".join(map(str, files)))
    raise SystemExit(subprocess.call(viewer_command(files, args.web, args.port)))
