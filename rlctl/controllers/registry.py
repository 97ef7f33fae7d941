"""Controllers by name: ``proportional``, ``pursuit``, ``random``, any of them ``+safeguards``.

Every controller is a TensorDict policy reading the env's physical keys and writing
``action`` in [-1, 1]^2, so the evaluator and TorchRL collectors treat them alike.
"""

from __future__ import annotations

from tensordict.nn import TensorDictModule, TensorDictSequential

from rlctl.controllers.baselines import (
    CONTROLLER_KEYS,
    ControlSpec,
    Proportional,
    Pursuit,
    RandomController,
)
from rlctl.controllers.safeguards import SAFEGUARD_FLAGS, Safeguarded, SafeguardSpec
from rlctl.sim.physics import FlightLimits

BASE_CONTROLLERS = ("proportional", "pursuit", "random")
SAFEGUARD_SUFFIX = "+safeguards"


def known_controllers() -> list[str]:
    return [*BASE_CONTROLLERS, *(name + SAFEGUARD_SUFFIX for name in BASE_CONTROLLERS)]


def safeguard_module(
    limits: FlightLimits, control: ControlSpec, spec: SafeguardSpec
) -> TensorDictModule:
    return TensorDictModule(
        Safeguarded(limits, control, spec),
        in_keys=["action", "rel_pos", "rel_heading", "set_velocity"],
        out_keys=["action", *SAFEGUARD_FLAGS],
    )


def with_safeguards(policy, limits, control, spec) -> TensorDictSequential:
    """Wrap any TensorDict policy that writes ``action`` in the safeguards."""
    return TensorDictSequential(policy, safeguard_module(limits, control, spec))


def make_controller(
    name: str,
    limits: FlightLimits,
    control: ControlSpec,
    safeguards: SafeguardSpec,
    seed: int = 0,
):
    base, _, suffix = name.partition("+")
    if base not in BASE_CONTROLLERS or suffix not in ("", "safeguards"):
        raise ValueError(
            f"controllers: unknown controller {name!r}; allowed: {', '.join(known_controllers())}"
        )
    module = {
        "proportional": lambda: Proportional(limits, control),
        "pursuit": lambda: Pursuit(limits, control),
        "random": lambda: RandomController(seed),
    }[base]()
    policy = TensorDictModule(module, in_keys=CONTROLLER_KEYS, out_keys=["action"])
    if suffix:
        return with_safeguards(policy, limits, control, safeguards)
    return policy
