"""``rlctl view RUN_DIR [--web]``: open a run's recordings in the rerun viewer.

Every ``.rrd`` under the run directory (eval.rrd, analysis.rrd, compare.rrd, ...) opens in
one viewer: native by default, or the offline web viewer bound to 127.0.0.1 with ``--web``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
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


def screenshot(files: list[Path], out: Path, port: int = 9877) -> Path:
    """Open the recordings in a headless viewer and save a screenshot (for tests/reports)."""
    # rerun.experimental is the headless-viewer API: loaded only when a screenshot is asked
    from rerun.experimental import ViewerClient

    exe = Path(sys.executable).parent / "rerun"
    viewer = ViewerClient.spawn(
        headless=True,
        port=port,
        hide_welcome_screen=True,
        executable_path=str(exe) if exe.exists() else None,
    )
    try:
        viewer.open([str(f) for f in files])
        viewer.save_screenshot(str(out))
    finally:
        viewer.quit()
    return out


def main(argv: list[str] | None = None) -> None:
    """``rlctl view`` on ``argv`` (the arguments after ``view``); exits with the viewer's status."""
    parser = argparse.ArgumentParser(prog="rlctl view", description=__doc__)
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--web", action="store_true", help="offline web viewer on 127.0.0.1")
    parser.add_argument("--port", type=int, help="web viewer port")
    parser.add_argument("--screenshot", type=Path, help="save a headless screenshot and exit")
    args = parser.parse_args(argv)
    files = recordings(args.run_dir)
    if args.screenshot:
        print(screenshot(files, args.screenshot))
        return
    print("opening " + ", ".join(map(str, files)))
    raise SystemExit(subprocess.call(viewer_command(files, args.web, args.port)))
