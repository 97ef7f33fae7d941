"""``rlctl compare SWEEP_DIR [RUN_DIR ...]``: group runs, write the comparison, keep inputs."""

from __future__ import annotations

import argparse
import csv
import io
from pathlib import Path

from rlctl.compare.plots import comparison_figure
from rlctl.compare.recording import write_compare_recording
from rlctl.compare.runs import CompareError, discover, environment_mismatch, group_runs
from rlctl.compare.table import (
    COLUMNS,
    comparison_rows,
    improvement_rows,
    markdown,
    per_run_markdown,
)
from rlctl.output.atomic import atomic_write_text
from rlctl.output.console import say


def _csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: "" if row[k] is None else row[k] for k in COLUMNS})
    return buf.getvalue()


def run_compare(
    paths: list[Path],
    out: Path | None = None,
    *,
    allow_mixed_env: bool = False,
    recording: bool = True,
) -> Path:
    """Write compare.md/csv/png/rrd into ``out`` (default: ``<first path>/compare``)."""
    runs, skipped = discover(paths)
    mismatch = environment_mismatch(runs)
    if mismatch and not allow_mixed_env:
        raise CompareError(
            "runs differ in environment parameters "
            f"({', '.join(mismatch)}): their approach speeds are not comparable; "
            "pass --allow-mixed-env to compare them anyway (flagged in compare.md)"
        )
    keys, groups = group_runs(runs)
    rows = comparison_rows(groups)
    out = Path(out) if out else Path(paths[0]) / "compare"
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "compare.csv", _csv(rows))
    text = markdown(
        rows, keys, skipped, mismatch, improvement_rows(groups), per_run_markdown(groups)
    )
    atomic_write_text(out / "compare.md", text)
    comparison_figure(out / "compare.png", groups)
    if recording:
        write_compare_recording(out / "compare.rrd", groups, run_id=f"compare/{out.resolve()}")
    say(text)
    say(f"comparison written to {out}")
    return out


def main(argv: list[str] | None = None) -> None:
    """``rlctl compare`` on ``argv`` (the arguments after ``compare``); exits 2 on a bad input."""
    parser = argparse.ArgumentParser(prog="rlctl compare", description=__doc__)
    parser.add_argument("paths", nargs="+", type=Path, help="sweep or run directories")
    parser.add_argument("--out", type=Path, help="output directory (default: FIRST/compare)")
    parser.add_argument(
        "--allow-mixed-env",
        action="store_true",
        help="compare runs whose environment parameters differ (flagged)",
    )
    parser.add_argument("--no-recording", action="store_true", help="skip compare.rrd")
    args = parser.parse_args(argv)
    try:
        run_compare(
            args.paths,
            args.out,
            allow_mixed_env=args.allow_mixed_env,
            recording=not args.no_recording,
        )
    except CompareError as err:
        parser.exit(2, f"rlctl compare: error: {err}\n")
