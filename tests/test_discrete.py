"""DISCRETE RL: grid files, the three lookups (torch, Python, C), verification and the CLI."""

import math
import random
import shutil
import subprocess

import pytest
import torch
from rerun.chunk import RrdReader

from rlctl.analysis.discrete import discretize
from rlctl.analysis.export_c import c_header
from rlctl.analysis.verify import verify_grid
from rlctl.controllers.baselines import ControlSpec
from rlctl.controllers.grid import GridLookup
from rlctl.controllers.safeguards import SafeguardSpec
from rlctl.evaluate.report import read_metrics_csv
from rlctl.policies.files import ArtifactError, write_payload
from rlctl.policies.learned import DiscretePolicy, load_grid
from rlctl.sim.physics import FlightLimits

from .conftest import COARSE, POLICY, RLCTL, ROOT


@pytest.fixture(scope="module")
def grid_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("grid") / "grid.pt"
    write_payload(path, discretize(POLICY, COARSE))
    return path


def random_observations(n: int, seed: int = 0) -> list[tuple[float, float, float]]:
    rng = random.Random(seed)
    return [
        (rng.uniform(-45000, 45000), rng.uniform(-45000, 45000), rng.uniform(-7.0, 7.0))
        for _ in range(n)
    ]


def test_grid_file_loads_safely_and_holds_the_network_output(grid_file):
    payload = torch.load(grid_file, weights_only=True)
    assert payload["actions"].shape == (*COARSE.shape, 2)
    grid = load_grid(grid_file)
    assert grid.variant == {"name": "heading_safeguards", "heading_only": True, "safeguards": True}
    assert grid.source_sha256 == __import__("hashlib").sha256(POLICY.read_bytes()).hexdigest()
    assert torch.all(grid.actions[..., 1] == 0)  # heading-only: speed padded, set by safeguard
    assert grid.actions[..., 0].abs().max() <= 1


def test_torch_and_python_lookups_agree_and_count_clamps(grid_file):
    grid = load_grid(grid_file)
    obs = random_observations(3000)
    table = grid.table()
    t = torch.tensor(obs, dtype=torch.float64)
    actions, outside = GridLookup(grid.actions, grid.spec)(t[:, :2], t[:, 2])
    expected = torch.tensor([table(*o) for o in obs])
    assert torch.equal(actions, expected)
    beyond = (t[:, 0].abs() > 30000 + 1500) | (t[:, 1].abs() > 30000 + 1500)
    assert torch.equal(outside, beyond)
    assert 0 < int(outside.sum()) < len(obs)


def test_lookup_rounds_to_the_nearest_cell_and_wraps_heading(grid_file):
    grid = load_grid(grid_file)
    table = grid.table()
    i, j = 2 + 10, -3 + 10  # x = 6 km, y = -9 km
    k = (1 + 12) % 24  # theta = 15 deg
    cell = tuple(grid.actions[i, j, k].tolist())
    assert table(6000 + 1400, -9000 - 1400, math.radians(15 + 7)) == cell
    assert table(6000, -9000, math.radians(15) + 2 * math.pi) == cell


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_c_header_returns_the_python_actions(grid_file, tmp_path):
    grid = load_grid(grid_file)
    (tmp_path / "grid.h").write_text(c_header(grid))
    obs = random_observations(5000, seed=1)
    (tmp_path / "obs.txt").write_text("\n".join(f"{x!r} {y!r} {t!r}" for x, y, t in obs))
    (tmp_path / "main.c").write_text(
        '#include <stdio.h>\n#include "grid.h"\n'
        "int main(void) { double x, y, t; float a[2];\n"
        '  while (scanf("%lf %lf %lf", &x, &y, &t) == 3) {\n'
        "    int c = rlctl_grid_lookup(x, y, t, a);\n"
        '    printf("%.9g %.9g %d\\n", a[0], a[1], c); }\n  return 0; }\n'
    )
    exe = tmp_path / "lookup"
    subprocess.run(
        ["cc", "-O2", "-Wall", "-Werror", "-o", exe, tmp_path / "main.c", "-lm"], check=True
    )
    out = subprocess.run(
        [exe], input=(tmp_path / "obs.txt").read_text(), capture_output=True, text=True, check=True
    ).stdout.split("\n")
    table = grid.table()
    for line, o in zip(out, obs, strict=False):
        a0, a1, clamped = line.split()
        expected = table(*o)
        assert (float(a0), float(a1)) == pytest.approx(expected, abs=0, rel=1e-7)
        assert bool(int(clamped)) == (abs(round(o[0] / 3000)) > 10 or abs(round(o[1] / 3000)) > 10)


def test_verification_passes_every_cell_with_safeguards(grid_file):
    grid = load_grid(grid_file)
    cfg = grid.train_config()
    report = verify_grid(grid, cfg.env.limits(), cfg.control, cfg.safeguards)
    assert report["cells_checked"] == math.prod(COARSE.shape)
    assert report["cells_failing"] == 0
    assert report["max_abs_heading_deg"] <= 90


def test_verification_catches_a_grid_whose_safeguards_are_off(grid_file):
    grid = load_grid(grid_file)
    off = SafeguardSpec(direction=False, speed=False, convergence=False)
    report = verify_grid(grid, FlightLimits(), ControlSpec(), off)
    assert report["cells_failing"] == report["cells_wrong_way_without_safeguards"] > 0


def test_truncated_or_foreign_grid_files_fail_clearly(grid_file, tmp_path):
    cut = tmp_path / "cut.pt"
    cut.write_bytes(grid_file.read_bytes()[:1000])
    with pytest.raises(ArtifactError, match="unreadable"):
        load_grid(cut)
    with pytest.raises(ArtifactError, match="format"):
        load_grid(POLICY)
    with pytest.raises(ArtifactError, match="expected variant 'full_action'"):
        load_grid(grid_file, expect_variant="full_action")
    payload = torch.load(grid_file, weights_only=True)
    payload["actions"] = payload["actions"][:-1]
    write_payload(tmp_path / "bad.pt", payload)
    with pytest.raises(ArtifactError, match="shape"):
        load_grid(tmp_path / "bad.pt")


def _run(*args, cwd):
    return subprocess.run([RLCTL, *args], cwd=cwd, capture_output=True, text=True, timeout=600)


@pytest.mark.slow  # four CLI commands end to end
def test_cli_discretize_eval_analyze_export(tmp_path):
    grid_args = ["grid.dx=3000", "grid.dy=3000", "grid.dtheta=15"]
    disc = _run(
        "discretize", f"policy={POLICY}", *grid_args, f"hydra.run.dir={tmp_path}/d", cwd=ROOT
    )
    assert disc.returncode == 0, disc.stderr
    grid = tmp_path / "d" / "grid.pt"
    assert "cells failing (direction or speed limits): **0**" in disc.stdout
    ev = _run(
        "eval",
        "controllers=[grid,proportional]",
        f"grid={grid}",
        "episodes=8",
        "scenarios=[spawn_ahead,out_of_domain]",
        "progress=false",
        "record.episodes=1",
        f"hydra.run.dir={tmp_path}/e",
        cwd=ROOT,
    )
    assert ev.returncode == 0, ev.stderr
    rows = read_metrics_csv(tmp_path / "e" / "metrics.csv")
    off = {r["scenario"]: 0 for r in rows}
    for r in rows:
        if r["controller"] == "grid":
            off[r["scenario"]] += int(r["out_of_grid"])
    assert off["out_of_domain"] > 0  # lateral 20-40 km: beyond the 30 km grid
    an = _run("analyze", f"policy={grid}", *grid_args, f"hydra.run.dir={tmp_path}/a", cwd=ROOT)
    assert an.returncode == 0, an.stderr
    for name in ("consistency.json", "consistency.md", "slice_+0deg.png", "analysis.rrd"):
        assert (tmp_path / "a" / name).stat().st_size > 0
    schema = RrdReader(tmp_path / "a" / "analysis.rrd").store().schema()
    paths = set(map(str, schema.entity_paths()))
    for entity in (
        "/analysis/maps/speed/image",
        "/analysis/field/chosen",
        "/analysis/field/flags/symmetry",
        "/analysis/field/overrides",  # the heading-only grid flies with the safeguards
    ):
        assert entity in paths
    assert "Index(timeline:heading_deg)" in map(str, schema.index_columns())  # degrees
    ex = _run("export-c", f"grid={grid}", f"hydra.run.dir={tmp_path}/c", cwd=ROOT)
    assert ex.returncode == 0, ex.stderr
    assert "rlctl_grid_lookup" in (tmp_path / "c" / "rlctl_grid.h").read_text()


def test_cli_bad_inputs_fail_before_work(tmp_path):
    bad = _run(
        "discretize", f"policy={POLICY}", "grid.dx=0", f"hydra.run.dir={tmp_path}/x", cwd=ROOT
    )
    assert bad.returncode != 0 and "grid.dx=0.0 is invalid" in bad.stderr
    bad = _run(
        "analyze", f"policy={POLICY}", "grid.x_max=-1", f"hydra.run.dir={tmp_path}/y", cwd=ROOT
    )
    assert bad.returncode != 0 and "grid.x_max=-1.0 is invalid" in bad.stderr
    bad = _run(
        "eval", "controllers=[grid]", f"grid={POLICY}", f"hydra.run.dir={tmp_path}/z", cwd=ROOT
    )
    assert bad.returncode != 0 and "format" in bad.stderr
    assert not (tmp_path / "z" / "metrics.csv").exists()


def test_discrete_policy_controller_applies_the_variant_safeguards(grid_file):
    grid = load_grid(grid_file)
    cfg = grid.train_config()
    assert isinstance(grid, DiscretePolicy)
    controller = grid.controller(cfg.env.limits(), cfg.control, cfg.safeguards)
    assert len(controller.module) == 2  # lookup + safeguards (heading-only variant)
