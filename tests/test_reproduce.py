"""``rlctl reproduce --quick``: every table of the paper, end to end through the CLI."""

import subprocess

import pytest

from .conftest import RLCTL, ROOT

pytestmark = pytest.mark.slow  # end-to-end through the CLI: minutes, not seconds

TITLES = [
    "### Catch-up",
    "### Close-up precision",
    "### Spawn ahead",
    "### CONT. RL vs DISCRETE RL",
    "### Safeguards",
    "### Generalization",
    "### Tight turns",
    "### Worst-case time to join",
]


def test_quick_reproduction_writes_every_table_into_its_run_dir(tmp_path):
    published = ROOT / "experiments" / "results" / "paper.md"
    before = published.read_bytes() if published.exists() else None
    run = subprocess.run(
        [RLCTL, "reproduce", "--quick", "progress=false", f"hydra.run.dir={tmp_path}"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=900,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    text = (tmp_path / "paper.md").read_text()
    for title in TITLES:
        assert title in text, title
    assert (tmp_path / "paper_boxplots.png").stat().st_size > 0
    spawn = text.split("### Spawn ahead")[1].split("###")[0]
    ratio_row = next(line for line in spawn.splitlines() if line.startswith("| ours / PROP"))
    assert ratio_row.split("|")[3].strip() == "1.00"  # PROPORTIONAL (2nd column) vs itself
    assert "SUPERVISED RL" in text and "reference (best known)" in text and "flown by" in text
    after = published.read_bytes() if published.exists() else None
    assert after == before  # the quick form never overwrites the published results
