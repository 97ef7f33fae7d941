"""Policy and grid files as controllers, each with the action path it was trained with.

A policy file holds the actor's weights and the YAML of the ``TrainConfig`` that trained
it; the controller recomputes the observation with the *training* distance scale and
re-applies the training variant's action path (heading-only padding, safeguards with the
training ``control``/``safeguards``), so a policy evaluates exactly as it was trained.
A grid file holds the network's own output on every cell (before any safeguard) and the
same training config.
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

import torch
from omegaconf import OmegaConf
from tensordict.nn import TensorDictSequential

from rlctl.controllers.grid import GRID_KEYS, GridLookup, GridTable, TrustMap
from rlctl.controllers.keyed import KeyedModule
from rlctl.controllers.learned import action_path, network_controller
from rlctl.policies.files import (
    GRID_FORMAT,
    TRUST_MAP_FORMAT,
    ArtifactError,
    read_payload,
    read_policy,
)
from rlctl.policies.networks import make_actor
from rlctl.schema.control import ControlSpec
from rlctl.schema.grid import GridSpec
from rlctl.schema.train import ALGO_SPECS, TrainConfig
from rlctl.sim.physics import FlightLimits


def _upgrade(tree: dict) -> dict:
    """Keys of files written before the schema cleanup, mapped to today's schema.

    ``env.num_envs`` (the evaluation batch) is gone from the physics; the direction
    safeguard's ``safeguards.margin`` is ``control.cone_margin`` (they must agree); the
    safeguards' fallback gain, before ``safeguards.gain`` existed, was ``control.gain``;
    each algorithm keeps only its own ``algo`` fields.
    """
    tree.get("env", {}).pop("num_envs", None)
    guards = tree.get("safeguards")
    if isinstance(guards, dict) and "gain" not in guards and "gain" in tree.get("control", {}):
        guards["gain"] = tree["control"]["gain"]
    margin = tree.get("safeguards", {}).pop("margin", None)
    cone = tree.get("control", {}).get("cone_margin", ControlSpec.cone_margin)
    if margin is not None and margin != cone:
        raise ArtifactError(
            f"trained with safeguards.margin={margin} != control.cone_margin={cone}: "
            "one cone margin is supported now (control.cone_margin)"
        )
    algo = tree.get("algo", {})
    if algo.get("name", "sac") not in ALGO_SPECS:
        raise ArtifactError(f"algo.name={algo.get('name')!r}: allowed one of {list(ALGO_SPECS)}")
    spec = ALGO_SPECS[algo.get("name", "sac")]
    known = set(spec.__dataclass_fields__)
    tree["algo"] = {k: v for k, v in algo.items() if k in known}
    return tree


def train_config_from_yaml(config_yaml: str, source: Path | str = "config") -> TrainConfig:
    """The ``TrainConfig`` a policy, grid or checkpoint file (``source``) was trained with."""
    try:
        tree = _upgrade(OmegaConf.to_container(OmegaConf.create(config_yaml)))
    except ArtifactError as err:
        raise ArtifactError(f"{source}: {err}") from None
    spec = ALGO_SPECS[tree["algo"].get("name", "sac")]
    merged = OmegaConf.merge(
        OmegaConf.structured(TrainConfig),
        {"algo": OmegaConf.structured(spec)},
        OmegaConf.create(tree),
    )
    return OmegaConf.to_object(merged)


def rl_controller(
    actor, train_cfg: TrainConfig, limits: FlightLimits, safeguards: bool | None = None
) -> TensorDictSequential:
    """Wrap a trained actor as a controller; ``train_cfg`` is the config that trained it.

    ``safeguards`` None follows the training variant; True forces them on (``rl+safeguards``);
    False gives the network's own action (what the discretized grid stores).
    """
    return network_controller(
        actor,
        train_cfg.env.distance_scale,
        heading_only=train_cfg.variant.heading_only,
        safeguards=train_cfg.variant.safeguards if safeguards is None else safeguards,
        limits=limits,
        control=train_cfg.control,
        spec=train_cfg.safeguards,
    )


def load_actor(path) -> tuple[torch.nn.Module, TrainConfig]:
    """(actor with its trained weights, TrainConfig) from a policy file or run directory."""
    payload = read_policy(path)
    train_cfg = train_config_from_yaml(payload["config"], path)
    actor = make_actor(train_cfg)
    weights = payload["actor"]
    if not all(torch.isfinite(v).all() for v in weights.values() if v.is_floating_point()):
        raise ArtifactError(f"{path}: the actor's weights are not all finite numbers (damaged?)")
    try:
        actor.load_state_dict(payload["actor"])
    except RuntimeError as err:
        raise ArtifactError(f"{path}: the actor does not match its own config ({err})") from err
    return actor, train_cfg


def load_rl_controller(path, limits: FlightLimits | None, safeguards: bool | None = None):
    """(controller, TrainConfig) from a policy file or run directory.

    ``limits`` None uses the physics the policy was trained with.
    """
    actor, train_cfg = load_actor(path)
    limits = train_cfg.env.limits() if limits is None else limits
    return rl_controller(actor, train_cfg, limits, safeguards), train_cfg


class DiscretePolicy:
    """A loaded, checked grid file."""

    def __init__(self, payload: dict, path: Path | None = None):
        self.path = path
        self.actions: torch.Tensor = payload["actions"]
        self.spec = GridSpec(**payload["grid"])
        self.variant: dict = payload["variant"]
        self.source_sha256: str = payload["source_sha256"]
        self.config_yaml: str = payload["config"]

    def train_config(self) -> TrainConfig:
        """The ``TrainConfig`` of the policy this grid was discretized from."""
        return train_config_from_yaml(self.config_yaml, self.path or "grid file")

    def controller(self, limits, control, safeguards, force_safeguards: bool = False):
        """``grid`` (the variant's own action path) or ``grid+safeguards`` (forced on).

        The stored actions are already (heading, speed): no padding, whatever the variant.
        """
        lookup = KeyedModule(
            GridLookup(self.actions, self.spec),
            in_keys=GRID_KEYS,
            out_keys=["action", "grid_clamped"],
        )
        return action_path(
            lookup,
            heading_only=False,
            safeguards=force_safeguards or self.variant["safeguards"],
            limits=limits,
            control=control,
            spec=safeguards,
        )

    def table(self) -> GridTable:
        """The grid as a plain-Python ``GridTable``, for one decision at a time."""
        return GridTable(self.actions, self.spec)


def load_grid(path: Path, expect_variant: str | None = None) -> DiscretePolicy:
    """Load and check a grid file; ``expect_variant`` must match the variant it came from."""
    path = Path(path)
    grid = DiscretePolicy(read_payload(path, GRID_FORMAT), path)
    grid.spec.validate(prefix=f"grid file {path}: grid")
    if tuple(grid.actions.shape) != (*grid.spec.shape, 2):
        raise ArtifactError(
            f"grid={path}: actions have shape {tuple(grid.actions.shape)}, its grid spec "
            f"needs {(*grid.spec.shape, 2)}"
        )
    actions = grid.actions
    if not (actions.dtype.is_floating_point and torch.isfinite(actions).all()):
        raise ArtifactError(f"grid={path}: its actions are not all finite numbers (damaged?)")
    if actions.abs().max() > 1.0:
        raise ArtifactError(
            f"grid={path}: actions up to {float(actions.abs().max()):g} in magnitude; "
            "allowed the normalized action box [-1, 1]"
        )
    if expect_variant is not None and grid.variant["name"] != expect_variant:
        raise ArtifactError(
            f"grid={path} was discretized from a {grid.variant['name']!r} policy; "
            f"expected variant {expect_variant!r}"
        )
    return grid


LEGACY_KEYS = {
    "env": {
        "roll_rate": None,
        "a_brake": None,
        "wind_speed": 0.0,
        "gust_sigma": 0.0,
        "gust_length": 533.4,
        "direction_constraint": "heading",
    },
    "safeguards": {"handoff_gain": None},
}
"""Keys a trust map written before them lacks, with the physics it was certified on."""


def load_trust_map(path: Path, grid: DiscretePolicy, limits, control, safeguards) -> TrustMap:
    """A ``rlctl certify`` trust map, checked against the grid the supervisor flies.

    The certificate is of a network with the physics it was trained on: it must be the
    network the grid was discretized from, on the same cells, flown with the same physics.
    """
    path = Path(path)
    payload = read_payload(path, TRUST_MAP_FORMAT)
    spec = GridSpec(**payload["grid"])
    spec.validate(prefix=f"trust map {path}: grid")
    trusted = payload["trusted"]
    if trusted.dtype != torch.bool or tuple(trusted.shape) != spec.shape:
        raise ArtifactError(
            f"supervisor.trust_map={path}: 'trusted' is {trusted.dtype} {tuple(trusted.shape)}, "
            f"its grid spec needs bool {spec.shape}"
        )
    if spec != grid.spec:
        raise ArtifactError(
            f"supervisor.trust_map={path} has grid {spec}, the grid file {grid.spec}: allowed "
            "a trust map certified on the grid's own cells (rlctl certify grid.*=...)"
        )
    for key, flown in (("env", limits), ("control", control), ("safeguards", safeguards)):
        # A key added since the map was written: the value every map before it certified.
        certified = {**LEGACY_KEYS.get(key, {}), **payload["limits" if key == "env" else key]}
        if certified != asdict(flown):
            raise ArtifactError(
                f"supervisor.trust_map={path} was certified with {key} {certified}, this run "
                f"flies {asdict(flown)}: allowed the {key} the certificate holds for"
            )
    if payload["policy_sha256"] != grid.source_sha256:
        raise ArtifactError(
            f"supervisor.trust_map={path} certifies policy {payload['policy_sha256'][:12]}..., "
            f"but the grid was discretized from {grid.source_sha256[:12]}...: allowed a trust "
            "map of the grid's own policy"
        )
    return TrustMap(trusted, spec, list(payload["properties"]))
