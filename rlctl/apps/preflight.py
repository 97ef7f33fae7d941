"""Check a run's config and files before Hydra creates (or rewrites) its run directory.

Hydra writes ``<run dir>/.hydra/`` before it calls the command, so a check inside the
command would leave a stub directory behind, or overwrite the record of an existing run
(a refused ``resume=``). ``preflight`` composes the same config with Hydra's compose API
(every override, parsed by Hydra's own parser), runs the command's checks (values,
controller names, the files they name, opened as the command will open them) and returns
the overrides to run with: a resume always continues in the directory it resumes.
"""

from __future__ import annotations

import fcntl
from pathlib import Path

from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.types import RunMode
from omegaconf import OmegaConf, open_dict

from rlctl.conf import CONF_DIR, defaults_groups, group_options
from rlctl.schema.checks import ConfigError, require

CONFIG_NAMES = {"export-c": "export_c"}
LOCK_NAME = ".rlctl-lock"


RENAMED = {
    "env.num_envs": "batch_size (rlctl eval, reproduce) or eval.batch_size (rlctl train)",
    "safeguards.margin": "control.cone_margin (one cone for PROPORTIONAL and the safeguard)",
}
"""Keys that were renamed: an override of the old name fails with this hint."""


def _parsed(overrides: list[str]):
    """Hydra's own reading of the overrides: not flags (``-m``), nor a flag's value
    (``--cfg hydra``); an override sets (``=``) or deletes (``~``) a key."""
    items = [o for o in overrides if o[:1] != "-" and ("=" in o or o[:1] == "~")]
    return OverridesParser.create().parse_overrides(items)


def check_renamed(overrides: list[str]) -> None:
    """Refuse an override of a renamed key, naming its successor (multiruns included)."""
    for o in _parsed(overrides):
        if o.key_or_group in RENAMED:
            raise ConfigError(f"{o.key_or_group} was renamed: use {RENAMED[o.key_or_group]}")


def check_optional_groups(command: str, overrides: list[str]) -> None:
    """Refuse an option of an ``optional`` group (``experiment``, ``hparams_search``) that
    does not exist: Hydra skips it silently, so ``experiment=typo`` would train the default
    variant (multiruns included)."""
    entries = defaults_groups(CONFIG_NAMES.get(command, command))
    optional = {entry.group for entry in entries if entry.optional}
    items = [o for o in overrides if o[:1] != "-" and "=" in o]
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        loader = GlobalHydra.instance().config_loader()  # glob() sweeps need it to expand
        for o in OverridesParser.create(config_loader=loader).parse_overrides(items):
            if o.key_or_group not in optional or o.is_delete():
                continue
            known = group_options(loader, o.key_or_group)
            chosen = o.sweep_string_iterator() if o.is_sweep_override() else [o.value()]
            for name in chosen:
                require(
                    str(name) in known,
                    o.key_or_group,
                    name,
                    f"one of {known} (~{o.key_or_group}: none)",
                )


def _value(overrides: list[str], key: str):
    """The value the last override of ``key`` sets (Hydra's parsing: quotes, null, ~key)."""
    found = None
    for o in _parsed(overrides):
        if o.key_or_group == key:
            found = None if o.is_delete() else o.value()
    return None if found is None else str(found)


def _compose(command: str, overrides: list[str]):
    """(typed config, its hydra node) of a single run, as Hydra will compose it."""
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        cfg = compose(
            CONFIG_NAMES.get(command, command), overrides=overrides, return_hydra_config=True
        )
    with open_dict(cfg):
        hydra_node = cfg.pop("hydra")
    return OmegaConf.to_object(cfg), hydra_node


def _resume_overrides(overrides: list[str]) -> list[str]:
    """``resume=RUN`` continues in RUN: add ``hydra.run.dir=RUN``, or refuse another one."""
    resume = _value(overrides, "resume")
    if resume is None:
        return overrides
    run_dir = _value(overrides, "hydra.run.dir")
    if run_dir is None:
        return [*overrides, f"hydra.run.dir='{resume}'"]
    if Path(run_dir).resolve() != Path(resume).resolve():
        raise ConfigError(
            f"hydra.run.dir={run_dir!r} is invalid: allowed the resumed run directory "
            f"{resume!r} (a resumed run continues where it started)"
        )
    return overrides


def _check_train(cfg, run_dir: str | None) -> None:
    # this command's checks, imported when it runs (its job needs them next)
    from rlctl.schema.train import validate_train
    from rlctl.train import checkpoint as ckpt
    from rlctl.train.builders import connect_ray

    validate_train(cfg)
    if cfg.collector.backend == "ray":  # before any file: an unreachable cluster writes none
        connect_ray(cfg.collector.ray)
    if cfg.resume is not None:
        ckpt.resume_from(Path(cfg.resume), ckpt.run_config_yaml(cfg))
    elif run_dir is not None and (Path(run_dir) / "checkpoints" / "latest").exists():
        raise ConfigError(
            f"hydra.run.dir={run_dir!r} is invalid: allowed a directory without a training "
            f"run in it (resume={run_dir} continues that one)"
        )


def _check_eval(cfg, run_dir) -> None:
    # this command's checks, imported when it runs (its job needs them next)
    from rlctl.evaluate.job import check_eval
    from rlctl.evaluate.runner import open_controllers

    check_eval(cfg)
    open_controllers(cfg, cfg.controllers)  # opens the files it names


def _check_analyze(cfg, run_dir) -> None:
    # this command's checks, imported when it runs (its job needs them next)
    from rlctl.analysis.job import load_certificate, resolve_subject
    from rlctl.schema.analysis import validate_analyze

    validate_analyze(cfg)
    resolve_subject(cfg)
    load_certificate(cfg)


def _check_discretize(cfg, run_dir) -> None:
    # this command's checks, imported when it runs (its job needs them next)
    from rlctl.policies.learned import load_actor
    from rlctl.schema.analysis import validate_discretize

    validate_discretize(cfg)
    load_actor(cfg.policy)


def _check_export_c(cfg, run_dir) -> None:
    # this command's checks, imported when it runs (its job needs them next)
    from rlctl.policies.learned import load_grid
    from rlctl.schema.analysis import validate_export_c

    validate_export_c(cfg)
    load_grid(Path(cfg.grid))


def _check_reproduce(cfg, run_dir) -> None:
    # this command's checks, imported when it runs (its job needs them next)
    from rlctl.evaluate.job import check_eval
    from rlctl.policies.learned import load_actor

    check_eval(cfg)
    for key in ("policy", "safeguarded_policy"):
        require(getattr(cfg, key) is not None, key, None, "a policy file or run directory")
        load_actor(getattr(cfg, key))


def _check_certify(cfg, run_dir) -> None:
    # this command's checks, imported when it runs (its job needs them next)
    from rlctl.certify.job import load_subject
    from rlctl.policies.files import policy_path
    from rlctl.schema.certify import validate_certify

    validate_certify(cfg)
    load_subject(policy_path(Path(cfg.policy)))  # the network must be one we can bound


def _check_stress(cfg, run_dir) -> None:
    # this command's checks, imported when it runs (its job needs them next)
    from rlctl.apps.stress import check_stress

    check_stress(cfg)  # opens the files it names, at every level


CHECKS = {
    "eval": _check_eval,
    "train": _check_train,
    "analyze": _check_analyze,
    "discretize": _check_discretize,
    "export-c": _check_export_c,
    "reproduce": _check_reproduce,
    "certify": _check_certify,
    "stress": _check_stress,
}


def preflight(command: str, overrides: list[str]) -> list[str]:
    """Raise ``ConfigError``/``ArtifactError`` for a bad single run; the overrides to run.

    Multiruns (``-m``, sweep syntax, ``hydra.mode=MULTIRUN``) and Hydra's own flags
    (``--cfg``, ``--help``, ...) pass through: each multirun job is checked when it starts.
    """
    if any(o.startswith("-") for o in overrides):
        return overrides
    if any(o.is_sweep_override() for o in _parsed(overrides)):
        return overrides
    if command == "train":
        overrides = _resume_overrides(overrides)
    cfg, hydra_node = _compose(command, overrides)
    if hydra_node.mode == RunMode.MULTIRUN:
        return overrides
    CHECKS[command](cfg, _value(overrides, "hydra.run.dir"))
    return overrides


_held: dict[str, object] = {}
"""Lock files this process holds, by directory: closing one (at exit, SIGKILL) releases it."""


def lock_dir(run_dir: Path) -> None:
    """An exclusive ``flock`` on ``<run_dir>/.rlctl-lock``, held until the process ends.

    The file stays when the run ends: unlinking it would let two runs lock two inodes.
    """
    key = str(Path(run_dir).resolve())
    if key in _held:
        return
    path = Path(run_dir) / LOCK_NAME
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        handle = open(path, "a")  # noqa: SIM115 - held open on purpose: the lock lives with it
    except OSError as err:  # read-only, a file in the way, no such device: the user's to fix
        raise ConfigError(
            f"hydra.run.dir={str(run_dir)!r} is invalid: allowed a directory rlctl can create "
            f"and write into ({err.strerror or err})"
        ) from None
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.close()
        raise ConfigError(
            f"hydra.run.dir={str(run_dir)!r} is invalid: allowed a directory no other run is "
            "writing into (another rlctl run holds it now)"
        ) from None
    _held[key] = handle


def lock_run_dir(overrides: list[str]) -> None:
    """Lock the directory ``hydra.run.dir`` names, before Hydra writes into it.

    Hydra's timestamped directories are locked by the run itself once it starts.
    """
    if any(o.startswith("-") for o in overrides):
        return
    if any(o.is_sweep_override() for o in _parsed(overrides)):
        return
    run_dir = _value(overrides, "hydra.run.dir")
    if run_dir is not None and "${" not in run_dir:
        lock_dir(Path(run_dir))
