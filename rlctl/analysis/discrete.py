"""DISCRETE RL: the network evaluated on every grid cell (paper III.B.d).

``Grid_NN[i, j, k] = NN(preprocess(observation_ijk))``. The grid holds the policy's own
output (heading-only actions padded to (heading, mid speed)), *before* any safeguard: the
safeguards are stateless and run after the lookup (``rlctl.controllers.grid``), exactly as
after the network, so ``grid`` behaves like ``rl`` and ``grid+safeguards`` adds them for a
full-action policy. The grid file (``rlctl.policies.files``) is a plain dict of tensors,
numbers and strings: actions, grid spec, variant, the source policy's SHA-256 and config.
"""

from __future__ import annotations

from pathlib import Path

import torch
from omegaconf import OmegaConf
from tensordict import TensorDict

from rlctl.controllers.baselines import straight_swarm_inputs
from rlctl.output.provenance import provenance
from rlctl.policies.files import GRID_FORMAT, file_sha256, policy_path
from rlctl.policies.learned import load_rl_controller
from rlctl.schema.grid import GridSpec


def grid_states(spec: GridSpec, swarm_speed: float) -> TensorDict:
    """Every cell as a batch of controller inputs (straight swarm, drone at swarm speed)."""
    rel_pos, rel_heading = spec.cells()
    return straight_swarm_inputs(rel_pos, rel_heading, swarm_speed)


@torch.no_grad()
def controller_actions(controller, spec: GridSpec, swarm_speed: float) -> TensorDict:
    """Run ``controller`` on every cell in one batched pass; returns its output TensorDict."""
    states = grid_states(spec, swarm_speed)
    out = controller(states.reshape(-1))
    return out.reshape(states.shape)


def discretize(source: Path, spec: GridSpec) -> dict:
    """Evaluate the trained network on every cell: the grid file's payload."""
    spec.validate()
    controller, train_cfg = load_rl_controller(source, None, safeguards=False)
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
        "source_sha256": file_sha256(policy_path(source)),
        "source": str(source),
        "config": OmegaConf.to_yaml(OmegaConf.structured(train_cfg)),
        "provenance": provenance(),
    }
