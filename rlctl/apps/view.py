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


def screenshot(
    files: list[Path], out: Path, port: int = 9877, at: tuple[str, int] | None = None
) -> Path:
    """Open the recordings in a headless viewer, wait until it reports nothing loading (a
    screenshot taken before shows a download banner and empty plots; rerun fetches later
    chunks on demand, so a very large recording may still show a partial download), move
    the time cursor to ``at`` = (timeline, value) if given, draw one frame so that the
    plots fit their data, and save a screenshot."""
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
        if at is not None:
            try:
                viewer.set_time(at[0], sequence=at[1], play_state="paused")
            except ConnectionError as err:  # the viewer's answer: no such timeline, ...
                why = str(err).splitlines()[0]
                raise SystemExit(f"rlctl view: error: --at {at[0]}={at[1]}: {why}") from None
        viewer.take_screenshot()  # a first frame with all the data: plots fit their ranges
        viewer.save_screenshot(str(out))
    finally:
        viewer.quit()
    return out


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
