"""Check a run's config and files before Hydra creates (or rewrites) its run directory.

Hydra writes ``<run dir>/.hydra/`` before it calls the command, so a check inside the
command would leave a stub directory behind, or overwrite the record of an existing run
(a refused ``resume=``). ``preflight`` composes the same config with Hydra's compose API,
runs the command's checks (values, controller names, the files they name) and returns the
overrides to run with: a resume always continues in the directory it resumes.
"""

from __future__ import annotations

import fcntl
from pathlib import Path

from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf, open_dict

from rlctl.analysis.job import resolve_subject
from rlctl.evaluate.job import check_eval
from rlctl.policies.files import read_policy
from rlctl.policies.learned import load_grid
from rlctl.policies.registry import ControllerContext, Controllers
from rlctl.schema.analysis import validate_analyze, validate_discretize, validate_export_c
from rlctl.schema.checks import ConfigError
from rlctl.schema.train import validate_train
from rlctl.train import checkpoint as ckpt

CONF_DIR = str(Path(__file__).resolve().parent.parent / "conf")
CONFIG_NAMES = {"export-c": "export_c"}


def _compose(command: str, overrides: list[str]):
    """The typed config of a single run, as Hydra would compose it."""
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        cfg = compose(CONFIG_NAMES.get(command, command), overrides=overrides)
    with open_dict(cfg):
        cfg.pop("hydra", None)
    return OmegaConf.to_object(cfg)


def _override(overrides: list[str], key: str) -> str | None:
    found = [o.split("=", 1)[1] for o in overrides if o.split("=", 1)[0].lstrip("+~") == key]
    return found[-1] if found else None


def _resume_overrides(overrides: list[str]) -> list[str]:
    """``resume=RUN`` continues in RUN: add ``hydra.run.dir=RUN``, or refuse another one."""
    resume = _override(overrides, "resume")
    if resume in (None, "null"):
        return overrides
    run_dir = _override(overrides, "hydra.run.dir")
    if run_dir is None:
        return [*overrides, f"hydra.run.dir={resume}"]
    if Path(run_dir).resolve() != Path(resume).resolve():
        raise ConfigError(
            f"hydra.run.dir={run_dir!r} is invalid: allowed the resumed run directory "
            f"{resume!r} (a resumed run continues where it started)"
        )
    return overrides


def _check_train(cfg) -> None:
    validate_train(cfg)
    if cfg.resume is not None:
        ckpt.resume_from(Path(cfg.resume), ckpt.run_config_yaml(cfg))


def _check_eval(cfg) -> None:
    check_eval(cfg)
    Controllers(ControllerContext.from_eval(cfg), cfg.controllers)  # opens the files it names


def _check_analyze(cfg) -> None:
    validate_analyze(cfg)
    resolve_subject(cfg)


def _check_discretize(cfg) -> None:
    validate_discretize(cfg)
    read_policy(cfg.policy)


def _check_export_c(cfg) -> None:
    validate_export_c(cfg)
    load_grid(Path(cfg.grid))


def _check_reproduce(cfg) -> None:
    check_eval(cfg)
    for policy in (cfg.policy, cfg.safeguarded_policy):
        read_policy(policy)


CHECKS = {
    "eval": _check_eval,
    "train": _check_train,
    "analyze": _check_analyze,
    "discretize": _check_discretize,
    "export-c": _check_export_c,
    "reproduce": _check_reproduce,
}


def preflight(command: str, overrides: list[str]) -> list[str]:
    """Raise ``ConfigError``/``ArtifactError`` for a bad single run; the overrides to run.

    Multiruns and Hydra's own flags (``--cfg``, ``--help``, ``-m``, ...) pass through:
    each multirun job is checked when it starts, and fails alone.
    """
    if any(o.startswith("-") for o in overrides):
        return overrides
    if command == "train":
        overrides = _resume_overrides(overrides)
    cfg = _compose(command, [o for o in overrides if not o.startswith(("hydra.", "hydra/"))])
    CHECKS[command](cfg)
    return overrides


_held: list = []
"""Open lock files of this process: closing one (at exit, or SIGKILL) releases its lock."""


def lock_run_dir(overrides: list[str]) -> None:
    """A run directory named by ``hydra.run.dir`` belongs to one run at a time.

    An exclusive ``flock`` on ``<run dir>/.rlctl-lock``, held until the process ends; a
    second run into the same directory is refused before Hydra writes into it.
    """
    if any(o.startswith("-") for o in overrides):
        return
    run_dir = _override(overrides, "hydra.run.dir")
    if run_dir is None or "${" in run_dir:  # Hydra's own timestamped dirs do not collide
        return
    path = Path(run_dir) / LOCK_NAME
    path.parent.mkdir(parents=True, exist_ok=True)
    handle = open(path, "a")  # noqa: SIM115 - held open on purpose: the lock lives with it
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.close()
        raise ConfigError(
            f"hydra.run.dir={run_dir!r} is invalid: allowed a directory no other run is "
            "writing into (another rlctl run holds it now)"
        ) from None
    _held.append(handle)  # the file stays (unlinking it would let two runs lock two inodes)


LOCK_NAME = ".rlctl-lock"
