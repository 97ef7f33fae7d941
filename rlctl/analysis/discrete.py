"""DISCRETE RL: a lookup grid that replaces the network at run time (paper III.B.d).

``Grid_NN[i, j, k] = NN(preprocess(observation_ijk))``; at run time an observation is
rounded to its cell by the steps and the stored action is returned. The grid holds the
policy's own output (heading-only actions padded to (heading, mid speed)), *before* any
safeguard: the safeguards are stateless and run after the lookup, exactly as after the
network, so ``grid`` behaves like ``rl`` and ``grid+safeguards`` adds them for a
full-action policy.

A grid file is a plain dict of tensors, numbers and strings (``torch.load(weights_only=
True)``): actions, grid spec, variant, the source policy's SHA-256 and training config.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import torch
from omegaconf import OmegaConf
from tensordict import TensorDict
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn

from rlctl.analysis.grid import GridError, GridSpec
from rlctl.io import atomic_path

GRID_FORMAT = "rlctl-grid-1"
GRID_KEYS = ["rel_pos", "rel_heading"]


def file_sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def grid_states(spec: GridSpec, swarm_speed: float) -> TensorDict:
    """Every cell as a batch of controller inputs (straight swarm, drone at swarm speed)."""
    rel_pos, rel_heading = spec.cells()
    shape = rel_heading.shape
    set_velocity = torch.zeros(*shape, 2)
    set_velocity[..., 0] = swarm_speed
    return TensorDict(
        {
            "rel_pos": rel_pos,
            "rel_heading": rel_heading,
            "speed": torch.full(shape, swarm_speed),
            "set_velocity": set_velocity,
        },
        batch_size=shape,
    )


@torch.no_grad()
def controller_actions(controller, spec: GridSpec, swarm_speed: float) -> TensorDict:
    """Run ``controller`` on every cell in one batched pass; returns its output TensorDict."""
    states = grid_states(spec, swarm_speed)
    out = controller(states.reshape(-1))
    return out.reshape(states.shape)


class GridLookup(nn.Module):
    """Batched lookup: nearest cell's action; positions off the grid clamp to its edge."""

    def __init__(self, actions: torch.Tensor, spec: GridSpec):
        super().__init__()
        self.spec = spec
        self.register_buffer("actions", actions)

    def forward(self, rel_pos, rel_heading):
        i, j, k, outside = self.spec.index(rel_pos, rel_heading)
        return self.actions[i, j, k], outside


class GridTable:
    """The same lookup in plain Python, for one decision at a time (no tensor overhead).

    ``table(x, y, theta)`` -> the stored action tuple; a closure over local constants, so a
    decision is a handful of float operations and one list index.
    """

    def __init__(self, actions: torch.Tensor, spec: GridSpec):
        self.lookup = _make_lookup(actions, spec)

    def __call__(self, x: float, y: float, theta: float) -> tuple[float, ...]:
        return self.lookup(x, y, theta)


def _make_lookup(actions: torch.Tensor, spec: GridSpec):
    nx, ny = spec.half_counts
    n = spec.shape[2]
    half = n // 2
    inv_dx, inv_dy = 1.0 / spec.dx, 1.0 / spec.dy
    inv_t = 1.0 / math.radians(spec.dtheta)
    stride_i = (2 * ny + 1) * n
    table = [tuple(a) for a in actions.reshape(-1, actions.shape[-1]).tolist()]

    def lookup(x: float, y: float, theta: float, _round=round) -> tuple[float, ...]:
        i = _round(x * inv_dx)
        i = nx if i > nx else (-nx if i < -nx else i)
        j = _round(y * inv_dy)
        j = ny if j > ny else (-ny if j < -ny else j)
        return table[(i + nx) * stride_i + (j + ny) * n + (_round(theta * inv_t) + half) % n]

    return lookup


class DiscretePolicy:
    """A loaded grid file."""

    def __init__(self, payload: dict, path: Path | None = None):
        self.path = path
        self.actions: torch.Tensor = payload["actions"]
        self.spec = GridSpec(**payload["grid"])
        self.variant: dict = payload["variant"]
        self.source_sha256: str = payload["source_sha256"]
        self.config_yaml: str = payload["config"]

    def train_config(self):
        from rlctl.train.schema import TrainConfig

        merged = OmegaConf.merge(
            OmegaConf.structured(TrainConfig), OmegaConf.create(self.config_yaml)
        )
        return OmegaConf.to_object(merged)

    def controller(self, limits, control, safeguards, force_safeguards: bool = False):
        """``grid`` (the variant's own action path) or ``grid+safeguards`` (forced on)."""
        from rlctl.controllers.registry import safeguard_module

        modules = [
            TensorDictModule(
                GridLookup(self.actions, self.spec),
                in_keys=GRID_KEYS,
                out_keys=["action", "grid_clamped"],
            )
        ]
        if force_safeguards or self.variant["safeguards"]:
            modules.append(safeguard_module(limits, control, safeguards))
        return TensorDictSequential(*modules)

    def table(self) -> GridTable:
        return GridTable(self.actions, self.spec)


def discretize(policy_path: Path, spec: GridSpec) -> dict:
    """Evaluate the trained network on every cell: the grid file's payload."""
    from rlctl.controllers.rl import load_rl_controller
    from rlctl.train.checkpoint import policy_path as resolve_policy

    spec.validate()
    controller, train_cfg = load_rl_controller(policy_path, None, safeguards=False)
    out = controller_actions(controller, spec, train_cfg.env.swarm_speed)
    return {
        "format": GRID_FORMAT,
        "actions": out["action"].float().contiguous(),
        "grid": {k: float(getattr(spec, k)) for k in ("x_max", "y_max", "dx", "dy", "dtheta")},
        "variant": {
            "name": train_cfg.variant.name,
            "heading_only": bool(train_cfg.variant.heading_only),
            "safeguards": bool(train_cfg.variant.safeguards),
        },
        "source_sha256": file_sha256(resolve_policy(policy_path)),
        "source": str(policy_path),
        "config": OmegaConf.to_yaml(OmegaConf.structured(train_cfg)),
    }


def save_grid(path: Path, payload: dict) -> None:
    with atomic_path(Path(path)) as tmp:
        torch.save(payload, tmp)


def load_grid(path: Path, expect_variant: str | None = None) -> DiscretePolicy:
    """Load and check a grid file; ``expect_variant`` must match the variant it came from."""
    path = Path(path)
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise GridError(f"grid={path}: no such file") from None
    except Exception as err:
        raise GridError(f"grid={path}: unreadable ({type(err).__name__}: {err})") from err
    if not isinstance(payload, dict) or payload.get("format") != GRID_FORMAT:
        found = payload.get("format") if isinstance(payload, dict) else type(payload).__name__
        raise GridError(f"grid={path}: format {found!r}, expected {GRID_FORMAT!r}")
    grid = DiscretePolicy(payload, path)
    grid.spec.validate(prefix=f"grid file {path}: grid")
    if tuple(grid.actions.shape) != (*grid.spec.shape, 2):
        raise GridError(
            f"grid={path}: actions have shape {tuple(grid.actions.shape)}, its grid spec "
            f"needs {(*grid.spec.shape, 2)}"
        )
    if expect_variant is not None and grid.variant["name"] != expect_variant:
        raise GridError(
            f"grid={path} was discretized from a {grid.variant['name']!r} policy; "
            f"expected variant {expect_variant!r}"
        )
    return grid
