"""SUPERVISED RL: the allocation map is checked, applied, logged and drawn."""

from dataclasses import replace
from types import SimpleNamespace

import pytest
import torch
from rerun.chunk import RrdReader
from tensordict import TensorDict

from rlctl.analysis.discrete import discretize
from rlctl.controllers.baselines import proportional_command
from rlctl.controllers.supervisor import zone_index
from rlctl.evaluate.job import run_eval
from rlctl.policies.files import TRUST_MAP_FORMAT, read_payload, write_payload
from rlctl.policies.learned import load_trust_map
from rlctl.policies.registry import ControllerContext, make_controller
from rlctl.schema.checks import ArtifactError, ConfigError
from rlctl.schema.control import ControlSpec, SafeguardSpec
from rlctl.schema.grid import GridSpec
from rlctl.schema.supervisor import SupervisorSpec, ZoneSpec, validate_zone_map
from rlctl.sim.physics import FlightLimits

from .conftest import COARSE, POLICY, ROOT, compose_raw, eval_config


def zones(*specs):
    return SupervisorSpec(zones=[ZoneSpec(*s) for s in specs])


PAPER = zones(
    ("ahead", "rl", [-45, 45], [0, 28000]),
    ("left", "proportional", [45, 180], [0, 28000]),
    ("rest", "proportional", [-180, -45], [0, 28000]),
    ("far", "proportional", [-180, 180], [28000, None]),
)


@pytest.fixture(scope="module")
def grid_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("grid") / "grid.pt"
    write_payload(path, discretize(POLICY, COARSE))
    return path


def test_a_partition_of_the_plane_is_accepted():
    validate_zone_map(PAPER)


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        (
            zones(
                ("a", "rl", [-180, 180], [0, 5000]),
                ("b", "proportional", [-180, 180], [4000, None]),
            ),
            "overlap",
        ),
        (zones(("a", "rl", [-180, 90], [0, None])), "no zone covers bearing 90..180"),
        (
            zones(("a", "rl", [-180, 180], [0, 5000])),
            "no zone covers bearing -180..180 deg, distance 5000..inf",
        ),
        (zones(("a", "magic", [-180, 180], [0, None])), "controller='magic' is invalid"),
        (zones(("a", "rl", [10, -10], [0, None])), "bearing=[10, -10] is invalid"),
        (SupervisorSpec(zones=[]), "a non-empty list"),
    ],
)
def test_bad_maps_are_rejected_with_a_clear_message(spec, message):
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("]", r"\]")):
        validate_zone_map(spec)


def test_a_bad_map_in_the_config_fails_before_work():
    with pytest.raises(ConfigError, match="controller='magic'"):
        eval_config("supervisor.zones.0.controller=magic")
    assert compose_raw(["supervisor=paper"]).supervisor.name == "paper"


def test_zone_index_follows_bearing_and_distance():
    pos = torch.tensor(
        [
            [5000.0, 0.0],
            [0.0, 5000.0],
            [-5000.0, 0.0],
            [0.0, -5000.0],
            [40000.0, 0.0],
            [-5000.0, -1e-3],
        ]
    )
    assert zone_index(PAPER, pos).tolist() == [0, 1, 2, 2, 3, 2]  # 180 deg wraps to -180


def test_supervised_routes_by_zone_and_off_grid_to_proportional(grid_file):
    limits, control = FlightLimits(), ControlSpec()
    everywhere = zones(("all", "rl", [-180, 180], [0, None]))
    ctx = ControllerContext(
        limits, control, SafeguardSpec(), grid=str(grid_file), supervisor=everywhere
    )
    controller = make_controller("supervised", ctx)
    rel_pos = torch.tensor([[8000.0, 3000.0], [90000.0, 0.0]])  # on the grid / far off it
    td = TensorDict(
        {
            "rel_pos": rel_pos,
            "rel_heading": torch.zeros(2),
            "speed": torch.full((2,), 140.0),
            "set_velocity": torch.tensor([[140.0, 0.0], [140.0, 0.0]]),
        },
        batch_size=[2],
    )
    out = controller(td)
    assert out["grid_clamped"].tolist() == [False, True]
    heading, _ = proportional_command(rel_pos[1:], td["set_velocity"][1:], limits, control)
    assert out["action"][1, 0] == pytest.approx(float(heading[0]) / torch.pi, abs=1e-6)
    assert out["zone"].tolist() == [0, 0]


def test_supervised_eval_is_compliant_logs_zone_switches_and_draws_the_map(grid_file, tmp_path):
    cfg = eval_config(
        "controllers=[supervised,proportional]",
        f"grid={grid_file}",
        "supervisor=paper",
        "scenarios=[spawn_ahead,out_of_domain]",
        "episodes=24",
        "record.episodes=1",
    )
    summary = run_eval(cfg, tmp_path)
    for scenario in ("spawn_ahead", "out_of_domain"):
        s = summary[scenario]["supervised"]
        assert s["compliant"] and s["success_rate"] == 1.0
    assert (tmp_path / "allocation_map.png").stat().st_size > 0
    store = RrdReader(tmp_path / "eval.rrd").store()
    paths = {str(p) for p in store.schema().entity_paths()}
    assert "/runs/out_of_domain/supervised/ep0/events/zone" in paths
    assert {"/supervisor/map/ahead", "/supervisor/map/out_of_bound"} <= paths


def test_grid_is_needed_for_supervised():
    with pytest.raises(ConfigError, match="grid=None is invalid"):
        eval_config("controllers=[supervised]")
    assert GridSpec().shape == (41, 41, 72)


@pytest.mark.parametrize("variant", ["sac_heading_safeguards", "sac_full_action"])
def test_a_shipped_trust_map_loads_with_physics_keys_added_since(variant):
    """The maps were written before ``env.roll_rate``, ``env.a_brake`` and
    ``safeguards.handoff_gain`` existed: a key they lack holds the value they were certified
    on (``LEGACY_KEYS``), so they still certify the defaults, and not roll dynamics or
    slower braking."""
    path = ROOT / "experiments" / "results" / f"certify_{variant}" / "trust_map.pt"
    payload = read_payload(path, TRUST_MAP_FORMAT)
    assert "roll_rate" not in payload["limits"] and "a_brake" not in payload["limits"]
    grid = SimpleNamespace(spec=GridSpec(**payload["grid"]), source_sha256=payload["policy_sha256"])
    control, safeguards = ControlSpec(**payload["control"]), SafeguardSpec(**payload["safeguards"])
    limits = FlightLimits(**payload["limits"])
    assert load_trust_map(path, grid, limits, control, safeguards).trusted.any()
    with pytest.raises(ArtifactError, match="was certified with env"):
        load_trust_map(path, grid, replace(limits, roll_rate=60.0), control, safeguards)
    with pytest.raises(ArtifactError, match="was certified with env"):
        load_trust_map(path, grid, replace(limits, a_brake=1.3), control, safeguards)
