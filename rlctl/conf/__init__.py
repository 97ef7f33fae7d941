"""Hydra config tree (a package so Hydra finds it when rlctl is installed), and what the
commands read off it without composing: a command's defaults list and a group's options."""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

from omegaconf import OmegaConf

CONF_DIR = Path(__file__).resolve().parent


class DefaultsEntry(NamedTuple):
    """One group of a command's defaults list: ``optional group@package: option``."""

    group: str
    package: str
    optional: bool


def defaults_groups(config_name: str) -> list[DefaultsEntry]:
    """The groups of ``<config_name>.yaml``'s defaults list, in order (the schema entry and
    ``_self_`` are not groups)."""
    entries = []
    for entry in OmegaConf.load(CONF_DIR / f"{config_name}.yaml").get("defaults", []):
        if OmegaConf.is_dict(entry):
            (key,) = entry.keys()
            group, _, package = key.removeprefix("optional ").partition("@")
            entries.append(DefaultsEntry(group, package, key.startswith("optional ")))
    return entries


def group_options(config_loader, group: str) -> list[str]:
    """The options Hydra's ``config_loader`` sees for ``group`` (plugins' included), less
    the ConfigStore's ``*_schema`` entries, which are not a user's choice."""
    return [o for o in config_loader.get_group_options(group) if not o.endswith("_schema")]
