"""``rlctl COMMAND --help``: the groups the command composes and every key it takes, each
with its default and the schema's own description.

Hydra's help lists every group under the config directory (``algo`` for ``eval``) and the
ConfigStore's ``*_schema`` entries, and no key says what it means. The descriptions here
are the attribute docstrings of the schema dataclasses (``rlctl.schema``), read from their
source, so the help and the code cannot drift apart. Hydra's own help stays at
``--hydra-help``.
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import inspect
import textwrap
import typing

from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from omegaconf import OmegaConf

from rlctl.conf import CONF_DIR, defaults_groups, group_options
from rlctl.schema.store import register_schemas

HIDDEN_GROUPS = {"library"}
"""Groups the command composes that are not a user's choice (the scenario library and
the run-directory layout)."""
WIDTH = 96


@functools.cache
def field_docs(cls: type) -> dict[str, str]:
    """{field: docstring} of a dataclass: the string literal right after each field,
    inherited ones included."""
    docs: dict[str, str] = {}
    for base in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(base):
            continue
        (node,) = ast.parse(textwrap.dedent(inspect.getsource(base))).body
        body = node.body
        for field, after in zip(body, body[1:], strict=False):
            if (
                isinstance(field, ast.AnnAssign)
                and isinstance(field.target, ast.Name)
                and isinstance(after, ast.Expr)
                and isinstance(after.value, ast.Constant)
                and isinstance(after.value.value, str)
            ):
                docs[field.target.id] = " ".join(after.value.value.split())
    return docs


def _groups(config_name: str) -> list[str]:
    """``group: option, option`` lines of the groups in the command's defaults list, as
    Hydra sees them (plugins' options included), without the schema entries."""
    loader = GlobalHydra.instance().config_loader()

    def options(group: str) -> str:
        return ", ".join(group_options(loader, group))

    lines = []
    for group, package, _ in defaults_groups(config_name):
        if group not in HIDDEN_GROUPS:
            keys = f"  (keys {package}.*)" if package else ""
            lines.append(f"  {group}: {options(group)}{keys}")
    lines.append(f"  hydra/launcher: {options('hydra/launcher')}  (with -m, a sweep)")
    return lines


def _scalar(value) -> str:
    if OmegaConf.is_config(value):
        value = OmegaConf.to_container(value)
    text = "null" if value is None else str(value)
    return text if len(text) <= WIDTH else text[: WIDTH - 4] + " ..."


def _keys(cls: type, cfg, prefix: str = "") -> list[tuple[str, str, str]]:
    """(key, default, description) for every leaf of the schema ``cls`` under ``cfg``."""
    rows = []
    docs, hints = field_docs(cls), typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        key, hint, value = prefix + f.name, hints[f.name], cfg.get(f.name)
        if OmegaConf.is_dict(value) and dataclasses.is_dataclass(OmegaConf.get_type(value)):
            hint = OmegaConf.get_type(value)  # the group's own spec (algo=sac: SacSpec)
        sub = typing.get_args(hint)[-1] if typing.get_origin(hint) in (dict, list) else None
        if dataclasses.is_dataclass(hint):
            rows += _keys(hint, value, key + ".")
        elif typing.get_origin(hint) is list and dataclasses.is_dataclass(sub) and value:
            rows.append((key, _scalar(value), docs.get(f.name, "")))  # each entry's fields:
            rows += [(k, "", d) for k, _, d in _keys(sub, value[0], f"{key}[i].")]
        elif sub is not None and dataclasses.is_dataclass(sub) and value:
            names = ", ".join(value.keys())
            rows.append((key, f"{{{names}}}", docs.get(f.name, "")))
            example = value[next(iter(value.keys()))]  # each entry has the same keys
            rows += [(k, "", d) for k, _, d in _keys(sub, example, f"{key}.NAME.")]
        else:
            rows.append((key, _scalar(value), docs.get(f.name, "")))
    return rows


def _wrap(key: str, default: str, doc: str) -> list[str]:
    head = f"  {key} = {default}" if default else f"  {key}"
    if not doc:
        return [head]
    return [
        head,
        *textwrap.wrap(doc, WIDTH, initial_indent=" " * 6, subsequent_indent=" " * 6),
    ]


def command_help(command: str, summary: str, overrides: list[str] = ()) -> str:
    """The help text of ``rlctl COMMAND``; the defaults shown are those ``overrides`` give
    (``rlctl train experiment=sac_heading_safeguards --help``)."""
    name = command.replace("-", "_")
    register_schemas()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        cfg = compose(name, overrides=list(overrides))
        groups = _groups(name)
    schema = OmegaConf.get_type(cfg)
    lines = [
        f"rlctl {command}: {summary}",
        f"usage: rlctl {command} [key=value ...] [group=option ...]   (-m: a sweep)",
        "",
        "groups (group=option):",
        *groups,
        "",
        "keys (key = default, then what it means; `rlctl "
        f"{command} --cfg job` prints the composed config):",
    ]
    for key, default, doc in _keys(schema, cfg):
        lines += _wrap(key, default, doc)
    lines += ["", "Hydra's own options: --hydra-help"]
    return "\n".join(lines)
