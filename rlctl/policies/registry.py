"""Every controller name the commands accept, resolved in one place (BenchMARL-style).

A name is a registry entry, optionally with ``+safeguards`` where the entry allows it:

- ``proportional``, ``pursuit``, ``random``: the hand-written laws; ``+safeguards`` wraps
  them in the safeguards of the run's ``control``/``safeguards``; ``proportional_paper`` is
  PROPORTIONAL at the weak gain the project used before tuning (``PAPER_GAIN``);
- ``rl`` (``policy=``) and ``grid`` (``grid=``): a trained network or its grid, each with
  its training variant's action path; ``+safeguards`` forces the safeguards on;
- ``supervised`` (``grid=``, ``supervisor``): the allocation map over the grid;
- ``intercept``, ``intercept_axis``: the time-optimal straight-swarm law
  (``rlctl.controllers.intercept``), aiming at the set point or at the point on the swarm
  axis ``INTERCEPT_AXIS_AIM`` x end distance short of it;
- ``optimal``: the sampling-MPC, told each scenario's join distance and speed tolerance;
- ``reference``: per episode, the best of ``reference_members`` flown on the same episodes
  (``rlctl.evaluate.reference``; ``rlctl eval`` only).

``Controllers`` loads and checks the files once, before any work, and then builds a fresh
policy per (scenario, batch seed).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

from tensordict.nn import TensorDictModule

from rlctl.controllers.baselines import (
    PAPER_GAIN,
    Proportional,
    Pursuit,
    RandomController,
    module_keys,
)
from rlctl.controllers.grid import GridLookup
from rlctl.controllers.intercept import EDGE_DEG, Intercept
from rlctl.controllers.keyed import KeyedModule
from rlctl.controllers.optimal import Optimal
from rlctl.controllers.safeguards import with_safeguards
from rlctl.controllers.supervisor import GridActions, supervised_controller, zone_controllers
from rlctl.policies.files import ArtifactError
from rlctl.policies.learned import (
    DiscretePolicy,
    load_actor,
    load_grid,
    load_trust_map,
    rl_controller,
)
from rlctl.schema.checks import ConfigError, require
from rlctl.schema.control import ControlSpec, OptimalSpec, SafeguardSpec
from rlctl.schema.eval import EvalConfig
from rlctl.schema.supervisor import SupervisorSpec
from rlctl.sim.physics import FlightLimits
from rlctl.sim.scenario import ScenarioSpec

SAFEGUARD_SUFFIX = "+safeguards"


@dataclass
class ControllerContext:
    """What any controller may need: the run's physics and settings, and its files."""

    limits: FlightLimits
    control: ControlSpec
    safeguards: SafeguardSpec
    policy: str | None = None
    grid: str | None = None
    supervisor: SupervisorSpec = field(default_factory=SupervisorSpec)
    optimal: OptimalSpec = field(default_factory=OptimalSpec)

    @classmethod
    def from_eval(cls, cfg: EvalConfig) -> ControllerContext:
        """The context of an ``rlctl eval`` config: its physics, settings and files."""
        return cls(
            cfg.env.limits(),
            cfg.control,
            cfg.safeguards,
            cfg.policy,
            cfg.grid,
            cfg.supervisor,
            cfg.optimal,
        )


Factory = Callable[..., TensorDictModule]
"""``factory(controllers, scenario, seed, safeguards) -> policy``; ``safeguards`` is True
for a ``+safeguards`` name, None otherwise (the entry's own default)."""


@dataclass(frozen=True)
class Entry:
    """How to build a controller, the file it loads, whether ``+safeguards`` applies."""

    factory: Factory
    needs: str | None = None
    """The context file the entry loads: ``policy`` or ``grid``."""
    safeguardable: bool = True


def _baseline(make_module):
    """A hand-written law's factory: ``make_module(ctx, seed, scenario, safeguards)``,
    optionally wrapped in the safeguards."""

    def factory(ctrl: Controllers, scenario, seed, safeguards):
        ctx = ctrl.ctx
        module = make_module(ctx, seed, scenario, bool(safeguards))
        policy = KeyedModule(module, in_keys=module_keys(module), out_keys=["action"])
        if safeguards:
            return with_safeguards(policy, ctx.limits, ctx.control, ctx.safeguards)
        return policy

    return factory


def _rl(ctrl: Controllers, scenario, seed, safeguards):
    actor, train_cfg = ctrl.actor()
    return rl_controller(actor, train_cfg, ctrl.ctx.limits, safeguards)


def _grid(ctrl: Controllers, scenario, seed, safeguards):
    grid, grid_cfg = ctrl.grid(), ctrl.grid_config()
    return grid.controller(
        ctrl.ctx.limits, grid_cfg.control, grid_cfg.safeguards, force_safeguards=bool(safeguards)
    )


def _supervised(ctrl: Controllers, scenario, seed, safeguards):
    """Each zone's controller resolved here: ``rl`` = the grid's lookup, the rest the laws."""
    ctx, grid = ctrl.ctx, ctrl.grid()
    modules = {
        name: GridActions(GridLookup(grid.actions, grid.spec), ctrl.trust_map())
        if name == "rl"
        else LAWS[name](ctx, seed)
        for name in zone_controllers(ctx.supervisor)
    }
    return supervised_controller(ctx.supervisor, modules, ctx.limits, ctx.control, ctx.safeguards)


def _optimal(ctrl: Controllers, scenario: ScenarioSpec, seed, safeguards):
    ctx = ctrl.ctx
    module = Optimal(ctx.limits, ctx.control, scenario, spec=ctx.optimal, seed=seed)
    return KeyedModule(module, in_keys=module_keys(module), out_keys=["action"])


INTERCEPT_AXIS_AIM = 0.6
"""``intercept_axis`` aims this fraction of the end distance short of the set point."""


def _intercept(aim: float) -> Factory:
    """Under the safeguards it flies inside their cone (90 - ``control.cone_margin``):
    at its own 89.5 deg edge the direction rule would fly PROPORTIONAL's heading instead."""

    def make(ctx, seed, scenario, safeguards):
        guarded = safeguards and ctx.safeguards.direction
        edge = 90.0 - ctx.control.cone_margin if guarded else EDGE_DEG
        return Intercept(ctx.limits, ctx.control, scenario.end_distance, aim, edge_deg=edge)

    return _baseline(make)


def _reference(ctrl: Controllers, scenario, seed, safeguards):
    raise ConfigError(
        "controllers='reference' is flown by rlctl eval only (the best of its members per "
        "episode, not one policy)"
    )


LAWS = {
    "proportional": lambda ctx, seed: Proportional(ctx.limits, ctx.control),
    "proportional_paper": lambda ctx, seed: Proportional(
        ctx.limits, replace(ctx.control, gain=PAPER_GAIN)
    ),
    "pursuit": lambda ctx, seed: Pursuit(ctx.limits, ctx.control),
    "random": lambda ctx, seed: RandomController(seed),
}
"""The hand-written laws as plain modules on the controller keys."""

REGISTRY: dict[str, Entry] = {
    **{name: Entry(_baseline(lambda c, k, *_, m=make: m(c, k))) for name, make in LAWS.items()},
    "rl": Entry(_rl, needs="policy"),
    "grid": Entry(_grid, needs="grid"),
    "supervised": Entry(_supervised, needs="grid", safeguardable=False),
    "intercept": Entry(_intercept(0.0)),
    "intercept_axis": Entry(_intercept(INTERCEPT_AXIS_AIM)),
    "optimal": Entry(_optimal, safeguardable=False),
    "reference": Entry(_reference, safeguardable=False),
}
REFERENCE = "reference"
NEEDS = {"policy": "a policy file or run directory", "grid": "a grid file from rlctl discretize"}


def known_controllers() -> list[str]:
    """Every accepted name, ``+safeguards`` forms included."""
    names = []
    for name, entry in REGISTRY.items():
        names += [name, name + SAFEGUARD_SUFFIX] if entry.safeguardable else [name]
    return names


def builtin_controllers() -> list[str]:
    """The names that need no file and fly any scenario: the laws, ``+safeguards`` forms."""
    return [
        n
        for n in known_controllers()
        if REGISTRY[n.partition("+")[0]].needs is None
        and REGISTRY[n.partition("+")[0]].safeguardable
    ]


def _parse(name: str) -> tuple[Entry, bool]:
    base, plus, suffix = name.partition("+")
    entry = REGISTRY.get(base)
    if entry is None or (plus and (suffix != "safeguards" or not entry.safeguardable)):
        raise ConfigError(f"controllers={name!r} is invalid: allowed one of {known_controllers()}")
    return entry, bool(plus)


def check_controller_names(names: list[str], policy: str | None, grid: str | None) -> None:
    """A non-empty list of known names, and the files they need named (none is opened)."""
    require(len(names) > 0, "controllers", names, f"a non-empty list of {known_controllers()}")
    require(len(set(names)) == len(names), "controllers", names, "no duplicates")
    for name in names:  # every name, before the files
        _parse(name)
    _check_needs(names, policy, grid)


def check_reference_members(members: list[str]) -> None:
    """``reference_members``: a non-empty list of controllers that need no file (the
    reference is a physical limit, not a learned result) and are not the reference."""
    allowed = [n for n in known_controllers() if n != REFERENCE and _parse(n)[0].needs is None]
    require(len(members) > 0, "reference_members", members, f"a non-empty list of {allowed}")
    for name in members:
        require(name in allowed, "reference_members", name, f"one of {allowed}")
    require(len(set(members)) == len(members), "reference_members", members, "no duplicates")


def uses_policy(names: list[str]) -> bool:
    """Whether any of ``names`` flies the ``policy=`` file."""
    return any(_parse(n)[0].needs == "policy" for n in names)


def _check_needs(names: list[str], policy: str | None, grid: str | None) -> None:
    given = {"policy": policy, "grid": grid}
    for key, what in NEEDS.items():
        users = [n for n in REGISTRY if REGISTRY[n].needs == key]
        if any(_parse(n)[0].needs == key for n in names):
            require(
                given[key] is not None,
                key,
                given[key],
                f"{what} when controllers include {' or '.join(users)}",
            )


class Controllers:
    """Controllers by name for one run: files loaded once, a fresh policy per batch."""

    def __init__(self, ctx: ControllerContext, names: list[str]):
        _check_needs(names, ctx.policy, ctx.grid)
        self.ctx, self.names = ctx, list(names)
        self._actor = self._grid = None
        needs = {_parse(n)[0].needs for n in names}
        variant = None
        if "policy" in needs:
            variant = self.actor()[1].variant.name
        if "grid" in needs:
            self._grid = load_grid(ctx.grid, expect_variant=variant)
            self._grid_cfg = self._grid.train_config()  # checked here, once, before any work
        self._trust = None
        if ctx.supervisor.trust_map is not None and "supervised" in names:
            self._trust = load_trust_map(
                ctx.supervisor.trust_map, self._grid, ctx.limits, ctx.control, ctx.safeguards
            )

    def trust_map(self):
        """The supervisor's trust map (``supervisor.trust_map``), or None."""
        return self._trust

    def actor(self):
        """(actor, TrainConfig) of ``policy=``, loaded on first use."""
        if self._actor is None:
            self._actor = load_actor(self.ctx.policy)
        return self._actor

    def grid(self) -> DiscretePolicy:
        """The grid file, loaded at construction; ``ArtifactError`` if no name needed one."""
        if self._grid is None:
            raise ArtifactError("grid: no grid file loaded")
        return self._grid

    def grid_config(self):
        """The ``TrainConfig`` of the policy the grid was discretized from."""
        self.grid()
        return self._grid_cfg

    def file_controls(self) -> list:
        """The ``control`` the loaded policy and grid files fly with: their own, not the
        run's, so the guarantee's domain is checked against their cone margins too."""
        configs = []
        if self._actor is not None:
            configs.append(self._actor[1])
        if self._grid is not None:
            configs.append(self._grid_cfg)
        return [c.control for c in configs]

    def make(self, name: str, scenario: ScenarioSpec, seed: int = 0):
        """The policy ``name`` for one batch of ``scenario`` episodes."""
        entry, safeguarded = _parse(name)
        return entry.factory(self, scenario, seed, True if safeguarded else None)


def make_controller(name: str, ctx: ControllerContext, seed: int = 0, scenario=None):
    """One controller by name (analysis, tests): ``Controllers`` for a single use."""
    return Controllers(ctx, [name]).make(name, scenario or ScenarioSpec(), seed)
