"""The ``rlctl analyze`` / ``discretize`` / ``export-c`` jobs: config -> run directory."""

from __future__ import annotations

import json
import time
from pathlib import Path

from rlctl.analysis.charts import slice_figure
from rlctl.analysis.consistency import CHECKS, analyze_controller, domain_split, run_checks
from rlctl.analysis.discrete import discretize
from rlctl.analysis.export_c import write_c_header
from rlctl.analysis.recording import write_analysis_recording
from rlctl.analysis.verify import verification_markdown, verify_grid
from rlctl.output.atomic import atomic_write_text
from rlctl.output.console import say
from rlctl.policies.files import (
    CERTIFICATE_FORMAT,
    GRID_FORMAT,
    ArtifactError,
    file_format,
    file_sha256,
    policy_path,
    read_payload,
    write_payload,
)
from rlctl.policies.learned import load_grid, load_rl_controller
from rlctl.policies.registry import ControllerContext, builtin_controllers, make_controller
from rlctl.schema.analysis import (
    AnalyzeConfig,
    DiscretizeConfig,
    ExportCConfig,
    validate_analyze,
    validate_discretize,
    validate_export_c,
)
from rlctl.schema.checks import require
from rlctl.schema.grid import GridSpec


def resolve_subject(cfg: AnalyzeConfig):
    """(controller, limits, training config or None, label) for what ``cfg`` names.

    A built-in controller flies ``cfg.env`` physics; a policy or grid file its own.
    """
    if cfg.controller is not None:
        allowed = builtin_controllers()
        require(cfg.controller in allowed, "controller", cfg.controller, f"one of {allowed}")
        limits = cfg.env.limits()
        ctx = ControllerContext(limits, cfg.control, cfg.safeguards)
        return make_controller(cfg.controller, ctx), limits, None, cfg.controller
    path = Path(cfg.policy)
    if file_format(path) == GRID_FORMAT:
        grid = load_grid(path)
        train_cfg = grid.train_config()
        limits = train_cfg.env.limits()
        controller = grid.controller(limits, train_cfg.control, train_cfg.safeguards)
        return controller, limits, train_cfg, f"grid {path.name} ({grid.variant['name']})"
    controller, train_cfg = load_rl_controller(path, None)
    return controller, train_cfg.env.limits(), train_cfg, f"rl {path} ({train_cfg.variant.name})"


def consistency_markdown(label: str, report: dict) -> str:
    """``consistency.md``: the checks' table and headline numbers."""
    lines = [f"# Consistency checks: {label}", ""]
    lines += [
        f"Grid {report['grid_shape']} = {report['cells']} cells, "
        f"analysed in {report['seconds']:.2f} s.",
        "",
    ]
    failed = [n for n in CHECKS if report["checks"][n]["flagged"]]
    lines += [
        f"**Verdict: {'FAIL' if failed else 'PASS'}**"
        + (f": {', '.join(failed)} flagged cells." if failed else ": no cell flagged."),
        "",
        "| check | verdict | flagged cells | fraction | inside training domain | outside |",
        "|---|---|---|---|---|---|",
    ]
    for name in CHECKS:
        r = report["checks"][name]
        split = r.get("domain") or {"inside": "-", "outside": "-"}
        lines.append(
            f"| {name} | {'FAIL' if r['flagged'] else 'pass'} | {r['flagged']} | "
            f"{r['fraction']:.2%} | {split['inside']} | {split['outside']} |"
        )
    sym = report["checks"]["symmetry"]
    lines += [
        "",
        f"Symmetry: max heading error {sym['max_heading_error_deg']:.1f} deg, mean "
        f"{sym['mean_heading_error_deg']:.2f} deg, max speed error "
        f"{sym['max_speed_error']:.1f} m/s.",
    ]
    ratio = report["checks"]["goal_progress"]["min_closing_ratio"]
    if ratio is not None:
        lines.append(
            f"Goal progress: the worst cell closes at {ratio:.2f} x the best "
            "compliant closing speed."
        )
    if report.get("overrides"):  # who flew each cell: the checks judge the flown command
        shares = ", ".join(f"{rule} {share:.1%}" for rule, share in report["overrides"].items())
        lines.append(
            f"Safeguard overrides (share of cells where the rule replaced the policy's "
            f"command, drawn as dots on the charts): {shares}."
        )
    lines += _worst_cells_markdown(report)
    return "\n".join(lines) + "\n"


def _worst_cells_markdown(report: dict) -> list[str]:
    """Per failed check, its worst cells: position (km), drone heading, the command."""
    lines = []
    for name in CHECKS:
        worst = report["checks"][name]["worst_examples"]
        if not worst:
            continue
        lines += [
            "",
            f"Worst {name} cells (furthest past the threshold first):",
            "",
            "| x (km) | y (km) | drone heading (deg) | commanded heading (deg) | speed (m/s) "
            "| closing (m/s) |",
            "|---|---|---|---|---|---|",
        ]
        lines += [
            f"| {c['x'] / 1000:.1f} | {c['y'] / 1000:.1f} | {c['theta_deg']:+.0f} | "
            f"{c['heading_deg']:+.1f} | {c['speed']:.0f} | {c['closing']:.1f} |"
            for c in worst
        ]
    return lines


def load_certificate(cfg: AnalyzeConfig) -> dict | None:
    """The verdicts of ``cfg.certificate`` (``rlctl certify`` of the analysed policy, or of
    the grid's source policy, on the same grid), or None."""
    if cfg.certificate is None:
        return None
    require(cfg.policy is not None, "certificate", cfg.certificate, "with policy=PATH only")
    payload = read_payload(Path(cfg.certificate), CERTIFICATE_FORMAT)
    path = Path(cfg.policy)
    if file_format(path) == GRID_FORMAT:
        source = load_grid(path).source_sha256
    else:
        source = file_sha256(policy_path(path))
    if payload["policy_sha256"] != source:
        raise ArtifactError(
            f"certificate={cfg.certificate} certifies another policy than {cfg.policy}: "
            "allowed a certificate of the analysed policy"
        )
    grid = GridSpec(**payload["grid"])
    if grid != cfg.grid:
        raise ArtifactError(
            f"certificate={cfg.certificate} was certified on {grid}, this analysis uses "
            f"{cfg.grid}: allowed a certificate of the same grid"
        )
    return payload["status"]


def run_analyze(cfg: AnalyzeConfig, run_dir: Path) -> dict:
    """``rlctl analyze``: the analysis, the checks, charts and ``analysis.rrd``."""
    validate_analyze(cfg)
    run_dir.mkdir(parents=True, exist_ok=True)
    controller, limits, train_cfg, label = resolve_subject(cfg)
    start = time.perf_counter()
    analysis = analyze_controller(controller, cfg.grid, limits)
    checks = run_checks(analysis, cfg.checks)
    seconds = time.perf_counter() - start
    domain = None
    if train_cfg is not None:
        domain = train_cfg.scenario[train_cfg.train_scenario]
        for name in CHECKS:
            checks[name]["domain"] = domain_split(analysis.flags[name], cfg.grid, domain)
    report = {
        "subject": label,
        "grid": {k: getattr(cfg.grid, k) for k in ("x_max", "y_max", "dx", "dy", "dtheta")},
        "grid_shape": list(cfg.grid.shape),
        "cells": analysis.heading.numel(),
        "seconds": seconds,
        "checks": checks,
        "overrides": {rule: float(m.float().mean()) for rule, m in analysis.overrides.items()},
    }
    md = consistency_markdown(label, report)
    atomic_write_text(run_dir / "consistency.json", json.dumps(report, indent=2) + "\n")
    atomic_write_text(run_dir / "consistency.md", md)
    for theta in cfg.slices:
        k = cfg.grid.slice_index(theta)
        slice_figure(run_dir / f"slice_{theta:+.0f}deg.png", analysis, k, label, domain)
    write_analysis_recording(
        run_dir / "analysis.rrd",
        analysis,
        run_id=f"analyze/{run_dir.resolve()}",
        report_md=md,
        certificate=load_certificate(cfg),
    )
    say(md)
    say(f"run directory: {run_dir}")
    return report


def run_discretize(cfg: DiscretizeConfig, run_dir: Path) -> Path:
    """``rlctl discretize``: the grid file, then its exhaustive verification."""
    validate_discretize(cfg)
    payload = discretize(Path(cfg.policy), cfg.grid)
    out = Path(cfg.out) if cfg.out else run_dir / "grid.pt"
    write_payload(out, payload)
    grid = load_grid(out)
    train_cfg = grid.train_config()
    report = verify_grid(grid, train_cfg.env.limits(), train_cfg.control, train_cfg.safeguards)
    report["grid_file"] = str(out)
    run_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_text(run_dir / "verification.json", json.dumps(report, indent=2) + "\n")
    md = verification_markdown(report)
    atomic_write_text(run_dir / "verification.md", md)
    say(md)
    say(
        f"grid file: {out} ({grid.actions.shape[0]}x{grid.actions.shape[1]}x"
        f"{grid.actions.shape[2]} cells)"
    )
    return out


def run_export_c(cfg: ExportCConfig, run_dir: Path) -> Path:
    """``rlctl export-c``: the grid as a self-contained C header."""
    validate_export_c(cfg)
    grid = load_grid(Path(cfg.grid))
    out = Path(cfg.out) if cfg.out else run_dir / f"{cfg.prefix}.h"
    write_c_header(out, grid, cfg.prefix)
    say(f"C header: {out}")
    return out
